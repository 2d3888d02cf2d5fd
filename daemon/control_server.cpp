#include "daemon/control_server.hpp"

#include <fcntl.h>
#include <sys/epoll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace keystone::daemon {

namespace {

[[noreturn]] void fail(const std::string& what, int err) {
    throw std::runtime_error("Failed to " + what + ": " + std::strerror(err));
}

sockaddr_un socketAddress(const std::string& path) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path.empty() || path.size() >= sizeof addr.sun_path)
        throw std::runtime_error("Socket path '" + path + "' is empty or longer than " +
                                 std::to_string(sizeof addr.sun_path - 1) + " bytes");
    std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
    return addr;
}

PeerCredentials peerOf(int fd) {
    PeerCredentials p;
    ucred cred{};
    socklen_t len = sizeof cred;
    if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0) {
        p.pid = cred.pid;
        p.uid = cred.uid;
        p.gid = cred.gid;
    }
#ifdef SO_PEERGROUPS
    // SO_PEERCRED carries the primary group only; a user put into the
    // control group as a supplementary group is found here.
    std::vector<gid_t> groups(64);
    socklen_t glen = static_cast<socklen_t>(groups.size() * sizeof(gid_t));
    int r = ::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &glen);
    if (r < 0 && errno == ERANGE) {
        groups.resize(glen / sizeof(gid_t));
        r = ::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &glen);
    }
    if (r == 0) {
        groups.resize(glen / sizeof(gid_t));
        p.groups = std::move(groups);
    }
#endif
    return p;
}

}  // namespace

struct ControlServer::Client {
    uint64_t id = 0;
    drivers::UniqueFd fd;
    Source io;
    PeerCredentials peer;
    std::string in;
    std::string out;
    bool subscribed = false;
    bool closing = false;  // close once `out` is flushed
    bool readDone = false;  // EOF seen or reading stopped
    bool dead = false;
};

ControlServer::ControlServer(EventLoop& loop, ControlServerOptions options, Handler handler)
    : loop_(loop), options_(std::move(options)), handler_(std::move(handler)) {
    const int n = sd_listen_fds(1);
    if (n >= 1 && sd_is_socket_unix(SD_LISTEN_FDS_START, SOCK_STREAM, 1, nullptr, 0) > 0) {
        // Socket activation: systemd made the socket, with the mode and group
        // of keystoned.socket, and removes it.
        listenFd_.reset(SD_LISTEN_FDS_START);
        const int flags = ::fcntl(listenFd_.get(), F_GETFL);
        ::fcntl(listenFd_.get(), F_SETFL, flags | O_NONBLOCK);
        ::fcntl(listenFd_.get(), F_SETFD, FD_CLOEXEC);
    } else {
        bindSocket();
    }
    listenSource_ = loop_.addIo(listenFd_.get(), EPOLLIN, [this](uint32_t) { onAccept(); });
    sweepSource_ = loop_.addDefer([this] { sweep(); });
}

ControlServer::~ControlServer() {
    clients_.clear();
    listenSource_.reset();
    sweepSource_.reset();
    if (ownSocketFile_) ::unlink(options_.path.c_str());
}

void ControlServer::bindSocket() {
    const sockaddr_un addr = socketAddress(options_.path);
    listenFd_.reset(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    if (!listenFd_) fail("create a socket", errno);

    struct stat st {};
    if (::lstat(options_.path.c_str(), &st) == 0) {
        if (!S_ISSOCK(st.st_mode))
            throw std::runtime_error("Failed to bind " + options_.path + ": exists and is not a socket");
        // A socket file left by a daemon that died is replaced; one that a
        // running daemon answers on is not.
        drivers::UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
        if (probe && ::connect(probe.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0)
            throw std::runtime_error("Failed to bind " + options_.path + ": another keystoned is listening on it");
        ::unlink(options_.path.c_str());
    }
    // The file appears with mode 0660 from the start, never briefly wider.
    const mode_t old = ::umask(0117);
    const int r = ::bind(listenFd_.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
    const int err = errno;
    ::umask(old);
    if (r != 0) fail("bind " + options_.path, err);
    ownSocketFile_ = true;
    if (::chmod(options_.path.c_str(), 0660) != 0) fail("set the mode of " + options_.path, errno);
    setControlGroup(options_.controlGroup);
    if (::listen(listenFd_.get(), 16) != 0) fail("listen on " + options_.path, errno);
}

void ControlServer::setControlGroup(std::optional<gid_t> group) {
    options_.controlGroup = group;
    if (ownSocketFile_ && group && ::chown(options_.path.c_str(), static_cast<uid_t>(-1), *group) != 0)
        std::fprintf(stderr, "keystoned: Failed to give %s to group %u: %s\n", options_.path.c_str(),
                     static_cast<unsigned>(*group), std::strerror(errno));
}

bool ControlServer::authorized(const PeerCredentials& peer) const {
    if (peer.uid == 0 || peer.uid == ::geteuid()) return true;
    if (!options_.controlGroup) return false;
    const gid_t g = *options_.controlGroup;
    return peer.gid == g || std::find(peer.groups.begin(), peer.groups.end(), g) != peer.groups.end();
}

void ControlServer::onAccept() {
    // Take every pending connection; the listen fd is level-triggered.
    for (;;) {
        drivers::UniqueFd fd(::accept4(listenFd_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
        if (!fd) {
            if (errno == EINTR || errno == ECONNABORTED) continue;
            if (errno != EAGAIN && errno != EWOULDBLOCK)
                std::fprintf(stderr, "keystoned: Failed to accept a control connection: %s\n", std::strerror(errno));
            return;
        }
        if (clients_.size() >= static_cast<size_t>(std::max(0, options_.maxClients))) {
            // One best-effort line, then close: the socket buffer of a fresh
            // connection always has room for it.
            const std::string line = toLine(errorReply(errc::kBusy, "too many clients"));
            [[maybe_unused]] const ssize_t n = ::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
            continue;
        }
        auto c = std::make_unique<Client>();
        c->id = nextClientId_++;
        c->peer = peerOf(fd.get());
        c->fd = std::move(fd);
        Client* raw = c.get();
        c->io = loop_.addIo(c->fd.get(), EPOLLIN, [this, raw](uint32_t revents) { onClientEvent(*raw, revents); });
        clients_.push_back(std::move(c));
    }
}

void ControlServer::onClientEvent(Client& c, uint32_t revents) {
    if (c.dead) return;
    if (revents & EPOLLOUT) flush(c);
    if (!c.dead && !c.readDone && (revents & (EPOLLIN | EPOLLHUP | EPOLLERR))) readFrom(c);
    if (!c.dead && (revents & EPOLLERR)) kill(c);
    if (!c.dead) updateEvents(c);
}

void ControlServer::readFrom(Client& c) {
    // Bounded work per wake-up, so one chatty client cannot hold the loop:
    // what is left is read on the next iteration (level-triggered).
    char buf[16384];
    for (int round = 0; round < 8 && !c.dead && !c.readDone; ++round) {
        const ssize_t n = ::recv(c.fd.get(), buf, sizeof buf, MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EINTR) continue;
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            kill(c);
            return;
        }
        if (n == 0) {
            c.readDone = true;
            c.closing = true;  // answer what is complete, then close
            break;
        }
        c.in.append(buf, static_cast<size_t>(n));
        size_t start = 0;
        for (;;) {
            const size_t nl = c.in.find('\n', start);
            if (nl == std::string::npos) break;
            handleLine(c, std::string_view(c.in).substr(start, nl - start));
            start = nl + 1;
            if (c.dead || c.readDone) break;
        }
        c.in.erase(0, start);
        if (!c.readDone && c.in.size() > kMaxLineBytes) {
            send(c, errorReply(errc::kLineTooLong, "line longer than 65536 bytes; closing the connection"));
            c.in.clear();
            c.readDone = true;
            c.closing = true;
        }
    }
}

void ControlServer::handleLine(Client& c, std::string_view line) {
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.find_first_not_of(" \t") == std::string_view::npos) return;  // blank lines are not requests
    if (line.size() > kMaxLineBytes) {
        send(c, errorReply(errc::kLineTooLong, "line longer than 65536 bytes; closing the connection"));
        c.readDone = true;
        c.closing = true;
        return;
    }
    ParseResult parsed = parseRequest(line);
    if (auto* e = std::get_if<ProtocolError>(&parsed)) {
        send(c, errorReply(*e));
        return;
    }
    const Request& request = std::get<Request>(parsed);
    nlohmann::json reply;
    if (isMutating(request.command) && !authorized(c.peer)) {
        reply = errorReply(errc::kPermissionDenied,
                           std::string("'") + toString(request.command) + "' needs root or the control group");
    } else if (request.command == Command::Subscribe) {
        c.subscribed = true;
        reply = okReply({{"subscribed", true}});
    } else {
        try {
            reply = handler_(request);
        } catch (const std::exception& e) {
            reply = errorReply(errc::kFailed, e.what());
        }
    }
    if (request.id) reply["id"] = *request.id;
    send(c, reply);
}

void ControlServer::send(Client& c, const nlohmann::json& j) {
    if (c.dead) return;
    c.out += toLine(j);
    if (c.out.size() > options_.maxOutputBytes) {
        // It does not read what it asked for: drop it rather than buffer
        // without bound or wait for it.
        kill(c);
        return;
    }
    flush(c);
}

void ControlServer::flush(Client& c) {
    while (!c.dead && !c.out.empty()) {
        const ssize_t n = ::send(c.fd.get(), c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EINTR) continue;
            if (errno == EAGAIN || errno == EWOULDBLOCK) return;
            kill(c);
            return;
        }
        c.out.erase(0, static_cast<size_t>(n));
    }
    if (!c.dead && c.closing && c.out.empty()) kill(c);
}

void ControlServer::updateEvents(Client& c) {
    uint32_t events = 0;
    if (!c.readDone) events |= EPOLLIN;
    if (!c.out.empty()) events |= EPOLLOUT;
    if (events == 0) {
        kill(c);
        return;
    }
    c.io.setIoEvents(events);
}

void ControlServer::kill(Client& c) {
    if (c.dead) return;
    c.dead = true;
    // Stop its events now; the Source itself goes in sweep(), outside its
    // own callback.
    c.io.disable();
    sweepSource_.oneshot();
}

void ControlServer::sweep() {
    clients_.remove_if([](const std::unique_ptr<Client>& c) { return c->dead; });
}

void ControlServer::broadcast(const nlohmann::json& event) {
    for (auto& c : clients_) {
        if (c->subscribed && !c->dead) {
            send(*c, event);
            if (!c->dead) updateEvents(*c);
        }
    }
}

}  // namespace keystone::daemon
