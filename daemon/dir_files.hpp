// Files below a directory descriptor: what the daemon writes into a
// directory a client passed (snapshots, recordings) and reads from a file a
// client passed (content). Only fixed names are created, with openat below
// the descriptor (never a path of the client's), so nothing lands outside
// the directory. Every function throws std::runtime_error naming `label`
// (the client's name for the directory or file) and the errno text.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <string>
#include <string_view>

#include "daemon/control_server.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::daemon {

// Writes NAME.tmp below `dir`, fsyncs it (when `sync`) and renames it to
// NAME: whole files only.
void writeAtAtomic(int dir, const std::string& name, std::string_view data, const std::string& label,
                   bool sync = true);
// fsync of the directory itself (its entries).
void syncDirectory(int dir, const std::string& label);
// Creates (when missing) and opens NAME below `dir` as a directory.
drivers::UniqueFd openSubdirectory(int dir, const std::string& name, const std::string& label);
// Creates the directory `path` and its parents when missing and opens it;
// the daemon's own rights (for root and its own user, who may name paths).
drivers::UniqueFd openDirectoryPath(const std::string& path);
bool directoryIsEmpty(int dir, const std::string& label);

// Reads a passed file whole, at most `maxBytes`.
std::string readAll(int fd, size_t maxBytes, const std::string& label);

// Whether a descriptor a client passed may be used as it asks: a regular
// file opened for reading, or a directory the client may write to (its
// mode bits against the client's uid and groups: a directory descriptor
// carries no write right of its own, the daemon writes with its own). An
// empty string when fine, else the reason.
std::string checkPassedFile(int fd);
// The same for a capture device: a character device open for reading and
// writing (V4L2 streaming maps its buffers read-write); empty when it is.
std::string checkPassedDevice(int fd);
std::string checkPassedDirectory(int fd, const PeerCredentials& peer);

}  // namespace keystone::daemon
