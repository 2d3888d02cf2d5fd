#include "daemon/dir_files.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace keystone::daemon {

namespace {

[[noreturn]] void fail(const std::string& what, const std::string& label, int err) {
    throw std::runtime_error("Failed to " + what + " " + label + ": " + std::strerror(err));
}

}  // namespace

void writeAtAtomic(int dir, const std::string& name, std::string_view data, const std::string& label, bool sync) {
    const std::string tmp = name + ".tmp";
    const std::string where = label + "/" + name;
    drivers::UniqueFd fd(::openat(dir, tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644));
    if (!fd) fail("create", where, errno);
    auto abandon = [&](const char* what, int err) {
        ::unlinkat(dir, tmp.c_str(), 0);
        fail(what, where, err);
    };
    size_t done = 0;
    while (done < data.size()) {
        const ssize_t n = ::write(fd.get(), data.data() + done, data.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) abandon("write", errno);
        done += static_cast<size_t>(n);
    }
    if (sync && ::fsync(fd.get()) != 0) abandon("fsync", errno);
    if (::close(fd.release()) != 0) abandon("write", errno);
    if (::renameat(dir, tmp.c_str(), dir, name.c_str()) != 0) abandon("rename into place", errno);
}

void syncDirectory(int dir, const std::string& label) {
    if (::fsync(dir) != 0) fail("fsync directory", label, errno);
}

drivers::UniqueFd openSubdirectory(int dir, const std::string& name, const std::string& label) {
    if (::mkdirat(dir, name.c_str(), 0755) != 0 && errno != EEXIST) fail("create", label + "/" + name, errno);
    drivers::UniqueFd fd(::openat(dir, name.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC | O_NOFOLLOW));
    if (!fd) fail("open", label + "/" + name, errno);
    return fd;
}

drivers::UniqueFd openDirectoryPath(const std::string& path) {
    std::error_code ec;
    std::filesystem::create_directories(path, ec);
    if (ec) throw std::runtime_error("Failed to create " + path + ": " + ec.message());
    drivers::UniqueFd fd(::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    if (!fd) fail("open", path, errno);
    return fd;
}

bool directoryIsEmpty(int dir, const std::string& label) {
    // A duplicate: closedir() closes what it was given.
    const int copy = ::fcntl(dir, F_DUPFD_CLOEXEC, 0);
    if (copy < 0) fail("read", label, errno);
    DIR* d = ::fdopendir(copy);
    if (!d) {
        const int err = errno;
        ::close(copy);
        fail("read", label, err);
    }
    ::rewinddir(d);
    bool empty = true;
    while (const dirent* e = ::readdir(d)) {
        if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) {
            empty = false;
            break;
        }
    }
    ::closedir(d);
    return empty;
}

std::string readAll(int fd, size_t maxBytes, const std::string& label) {
    std::string out;
    char buf[65536];
    // From the start whatever the client did with the offset.
    off_t offset = 0;
    for (;;) {
        const ssize_t n = ::pread(fd, buf, sizeof buf, offset);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) fail("read", label, errno);
        if (n == 0) break;
        offset += n;
        out.append(buf, static_cast<size_t>(n));
        if (out.size() > maxBytes)
            throw std::runtime_error("Failed to read " + label + ": larger than " + std::to_string(maxBytes >> 20) +
                                     " MiB");
    }
    return out;
}

std::string checkPassedFile(int fd) {
    struct stat st {};
    if (::fstat(fd, &st) != 0) return std::string("cannot stat the descriptor: ") + std::strerror(errno);
    if (!S_ISREG(st.st_mode)) return "the descriptor is not a regular file";
    const int flags = ::fcntl(fd, F_GETFL);
    if (flags < 0 || (flags & O_PATH) || (flags & O_ACCMODE) == O_WRONLY) return "the descriptor is not open for reading";
    return {};
}

std::string checkPassedDevice(int fd) {
    struct stat st {};
    if (::fstat(fd, &st) != 0) return std::string("cannot stat the descriptor: ") + std::strerror(errno);
    if (!S_ISCHR(st.st_mode)) return "the descriptor is not a character device";
    const int flags = ::fcntl(fd, F_GETFL);
    if (flags < 0 || (flags & O_PATH) || (flags & O_ACCMODE) != O_RDWR)
        return "the descriptor is not open for reading and writing";
    return {};
}

std::string checkPassedDirectory(int fd, const PeerCredentials& peer) {
    struct stat st {};
    if (::fstat(fd, &st) != 0) return std::string("cannot stat the descriptor: ") + std::strerror(errno);
    if (!S_ISDIR(st.st_mode)) return "the descriptor is not a directory";
    if (peer.uid == 0) return {};
    // What access(W_OK | X_OK) would say for the client: owner, then group,
    // then others, the first class that applies decides.
    mode_t bits = 0;
    if (st.st_uid == peer.uid) bits = (st.st_mode >> 6) & 7;
    else if (st.st_gid == peer.gid || std::find(peer.groups.begin(), peer.groups.end(), st.st_gid) != peer.groups.end())
        bits = (st.st_mode >> 3) & 7;
    else bits = st.st_mode & 7;
    if ((bits & 3) != 3) return "the client may not write to that directory";
    return {};
}

}  // namespace keystone::daemon
