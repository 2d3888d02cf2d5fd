#include "drivers/calibration_store.hpp"

#include <fcntl.h>
#include <stdio.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "drivers/files.hpp"

namespace keystone::drivers {

namespace {

// rename() that fails with EEXIST rather than replace `to`. Where the file
// system has no RENAME_NOREPLACE (EINVAL), a hard link and an unlink do the
// same; where it has no hard links either, a rename after a check (racy,
// but nothing else writes these names).
int renameNoReplace(const std::string& from, const std::string& to) {
    if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0) return 0;
    if (errno != EINVAL && errno != ENOSYS) return errno;
    if (::link(from.c_str(), to.c_str()) == 0) {
        ::unlink(from.c_str());
        return 0;
    }
    if (errno == EEXIST) return EEXIST;
    if (::access(to.c_str(), F_OK) == 0) return EEXIST;
    return ::rename(from.c_str(), to.c_str()) == 0 ? 0 : errno;
}

}  // namespace

std::string readStateFile(const std::string& path) {
    try {
        return readFile(path);
    } catch (const std::runtime_error& e) {
        throw UnreadableFile(e.what());
    }
}

vision::ProCamPair loadCalibrationFile(const std::string& path) {
    return vision::parseCalibration(readStateFile(path), path);
}

void saveCalibrationFile(const std::string& path, const vision::ProCamPair& pair) {
    writeFileAtomic(path, vision::serializeCalibration(pair));
}

std::string setAsideCorrupt(const std::string& path) {
    for (int n = 1;; ++n) {
        const std::string to = path + ".corrupt." + std::to_string(n);
        const int err = renameNoReplace(path, to);
        if (err == 0) return to;
        if (err != EEXIST || n == 1000)
            throw std::runtime_error("Failed to rename " + path + " to " + to + ": " + std::strerror(err));
    }
}

}  // namespace keystone::drivers
