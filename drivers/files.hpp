// Whole-file reads and crash-safe writes.
#pragma once

#include <string>
#include <string_view>

namespace keystone::drivers {

// Reads a whole file. Throws std::runtime_error "Failed to read PATH: reason".
std::string readFile(const std::string& path);

// Writes `data` to `path` so that a crash or power loss leaves either the old
// or the new file, never a torn one: write PATH.tmp.<pid>, fsync it, rename
// it over PATH, fsync the directory. Throws std::runtime_error naming the
// path and the errno text; the temporary file is removed on failure.
void writeFileAtomic(const std::string& path, std::string_view data);

}  // namespace keystone::drivers
