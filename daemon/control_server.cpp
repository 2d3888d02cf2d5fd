#include "daemon/control_server.hpp"

#include <fcntl.h>
#include <poll.h>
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
#include <utility>

namespace keystone::daemon {

namespace {

// Requests of one client handled per wake-up before the loop moves on.
constexpr int kRequestsPerWake = 4;
// Input read ahead of the requests handled; reading stops above it until
// the buffered lines are done (a line may be 64 KiB, so two fit).
constexpr size_t kInputCap = 2 * kMaxLineBytes + 2;
// Descriptors a client may have passed and not yet used.
constexpr size_t kMaxQueuedFds = 4;
// How long the listening socket rests when descriptors have run out.
constexpr uint64_t kAcceptBackoffUsec = 250000;

// One priority for all: a loop that is always busy (frames back to back on
// a loaded board) would never dispatch a lower one. Among sources ready at
// once sd-event takes the one that became ready first, so the pump, armed
// again after each round, lets everything else that waits go first.
// Hang-ups before new connections: a newcomer that would be refused makes
// the server reap the clients that have hung up first (reapHungUp).
constexpr int64_t kClientPriority = 0;
constexpr int64_t kListenPriority = 0;
constexpr int64_t kPumpPriority = 0;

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
    size_t consumed = 0;  // bytes of `in` already handled
    std::deque<drivers::UniqueFd> fds;  // passed, not yet taken by a request
    std::string out;
    uint64_t lastActivityUsec = 0;
    bool subscribed = false;
    bool awaiting = false;  // a deferred reply is due; later lines wait
    bool queued = false;    // has complete lines left for the pump
    bool closing = false;   // close once everything is answered and flushed
    bool readDone = false;  // EOF seen or reading stopped
    bool dead = false;

    bool hasLine() const { return in.find('\n', consumed) != std::string::npos; }
    size_t buffered() const { return in.size() - consumed; }
};

bool PeerCredentials::privileged() const { return uid == 0 || uid == ::geteuid(); }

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
    listenSource_.setPriority(kListenPriority);
    acceptBackoff_ = loop_.addTimer(0, [this](uint64_t) { listenSource_.enable(); });
    acceptBackoff_.disable();
    sweepSource_ = loop_.addDefer([this] { sweep(); });
    pumpSource_ = loop_.addDefer([this] { pump(); });
    pumpSource_.setPriority(kPumpPriority);
    idleSource_ = loop_.addTimer(0, [this](uint64_t) { onIdleCheck(); });
    idleSource_.disable();
    armIdleCheck();
}

ControlServer::~ControlServer() {
    clients_.clear();
    listenSource_.reset();
    acceptBackoff_.reset();
    sweepSource_.reset();
    pumpSource_.reset();
    idleSource_.reset();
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
    // A backlog deep enough for a burst of clients connecting at once (the
    // kernel caps it at net.core.somaxconn).
    if (::listen(listenFd_.get(), 64) != 0) fail("listen on " + options_.path, errno);
}

void ControlServer::setControlGroup(std::optional<gid_t> group) {
    options_.controlGroup = group;
    if (ownSocketFile_ && group && ::chown(options_.path.c_str(), static_cast<uid_t>(-1), *group) != 0)
        std::fprintf(stderr, "keystoned: Failed to give %s to group %u: %s\n", options_.path.c_str(),
                     static_cast<unsigned>(*group), std::strerror(errno));
}

void ControlServer::setIdleTimeout(double seconds) {
    options_.idleTimeoutSec = seconds;
    armIdleCheck();
}

bool ControlServer::authorized(const PeerCredentials& peer) const {
    if (peer.privileged()) return true;
    if (!options_.controlGroup) return false;
    const gid_t g = *options_.controlGroup;
    return peer.gid == g || std::find(peer.groups.begin(), peer.groups.end(), g) != peer.groups.end();
}

void ControlServer::onAccept() {
    // Take every pending connection; the listen fd is level-triggered.
    for (;;) {
        drivers::UniqueFd fd(::accept4(listenFd_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
        if (!fd) {
            const int err = errno;
            if (err == EINTR || err == ECONNABORTED) continue;
            if (err == EMFILE || err == ENFILE) {
                // The connection stays in the backlog and the socket stays
                // readable: rest it, or the loop spins on accept4.
                if (!descriptorsLogged_)
                    std::fprintf(stderr, "keystoned: Failed to accept a control connection: %s; pausing new "
                                         "connections while descriptors are short\n", std::strerror(err));
                descriptorsLogged_ = true;
                listenSource_.disable();
                acceptBackoff_.setTime(loop_.now() + kAcceptBackoffUsec);
                acceptBackoff_.oneshot();
                return;
            }
            if (err != EAGAIN && err != EWOULDBLOCK)
                std::fprintf(stderr, "keystoned: Failed to accept a control connection: %s\n", std::strerror(err));
            return;
        }
        descriptorsLogged_ = false;
        const PeerCredentials peer = peerOf(fd.get());
        std::string why;
        if (!admit(peer, &why)) {
            // One best-effort line, then close: the socket buffer of a fresh
            // connection always has room for it.
            const std::string line = toLine(errorReply(errc::kBusy, why));
            [[maybe_unused]] const ssize_t n = ::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
            continue;
        }
        auto c = std::make_unique<Client>();
        c->id = nextClientId_++;
        c->peer = peer;
        c->fd = std::move(fd);
        c->lastActivityUsec = loop_.now();
        Client* raw = c.get();
        c->io = loop_.addIo(c->fd.get(), EPOLLIN, [this, raw](uint32_t revents) { onClientEvent(*raw, revents); });
        c->io.setPriority(kClientPriority);
        clients_.push_back(std::move(c));
        ++live_;
    }
}

bool ControlServer::admit(const PeerCredentials& peer, std::string* why) {
    const size_t limit = static_cast<size_t>(std::max(0, options_.maxClients));
    const size_t reserved = static_cast<size_t>(std::max(0, options_.reservedSlots));
    auto sameUid = [&] {
        size_t n = 0;
        for (const auto& c : clients_) n += !c->dead && c->peer.uid == peer.uid;
        return n;
    };
    const size_t need = peer.privileged() ? limit + reserved : limit;
    if (live_ >= need) reapHungUp();
    if (live_ >= need) {
        *why = "too many clients";
        return false;
    }
    if (!peer.privileged() && sameUid() >= static_cast<size_t>(std::max(0, options_.maxClientsPerUid))) {
        reapHungUp();
        if (sameUid() >= static_cast<size_t>(std::max(0, options_.maxClientsPerUid))) {
            *why = "too many clients of uid " + std::to_string(peer.uid);
            return false;
        }
    }
    return true;
}

void ControlServer::reapHungUp() {
    // Clients that closed their end while their hang-up is still queued in
    // the loop would otherwise hold slots a newcomer needs. A client that
    // has closed both ways can read no reply, so nothing is lost.
    std::vector<pollfd> fds;
    std::vector<Client*> who;
    for (auto& c : clients_) {
        if (c->dead) continue;
        fds.push_back({c->fd.get(), POLLIN, 0});
        who.push_back(c.get());
    }
    if (fds.empty() || ::poll(fds.data(), fds.size(), 0) <= 0) return;
    for (size_t i = 0; i < fds.size(); ++i)
        if (fds[i].revents & (POLLHUP | POLLERR)) kill(*who[i]);
}

void ControlServer::onClientEvent(Client& c, uint32_t revents) {
    if (c.dead) return;
    if (revents & EPOLLOUT) flush(c);
    if (!c.dead && !c.readDone && (revents & (EPOLLIN | EPOLLHUP | EPOLLERR))) readFrom(c);
    if (!c.dead && (revents & EPOLLERR)) kill(c);
    if (!c.dead) process(c);
    if (!c.dead) updateEvents(c);
}

void ControlServer::readFrom(Client& c) {
    // Bounded work per wake-up: at most kInputCap buffered; what is left in
    // the socket is read once the buffered lines are done.
    char buf[16384];
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(int) * kMaxQueuedFds)];
    for (int round = 0; round < 8 && !c.dead && !c.readDone && c.buffered() < kInputCap; ++round) {
        iovec iov{buf, sizeof buf};
        msghdr msg{};
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control;
        msg.msg_controllen = sizeof control;
        const ssize_t n = ::recvmsg(c.fd.get(), &msg, MSG_DONTWAIT | MSG_CMSG_CLOEXEC);
        if (n < 0) {
            if (errno == EINTR) continue;
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            kill(c);
            return;
        }
        for (cmsghdr* cm = CMSG_FIRSTHDR(&msg); cm; cm = CMSG_NXTHDR(&msg, cm)) {
            if (cm->cmsg_level != SOL_SOCKET || cm->cmsg_type != SCM_RIGHTS) continue;
            const size_t count = (cm->cmsg_len - CMSG_LEN(0)) / sizeof(int);
            for (size_t i = 0; i < count; ++i) {
                int passed = -1;
                std::memcpy(&passed, CMSG_DATA(cm) + i * sizeof(int), sizeof passed);
                drivers::UniqueFd owned(passed);
                // More than a few unused ones: closed, not hoarded.
                if (c.fds.size() < kMaxQueuedFds) c.fds.push_back(std::move(owned));
            }
        }
        c.lastActivityUsec = loop_.now();
        if (n == 0) {
            c.readDone = true;
            c.closing = true;  // answer what is complete, then close
            break;
        }
        c.in.append(buf, static_cast<size_t>(n));
    }
}

void ControlServer::process(Client& c) {
    c.queued = false;
    for (int handled = 0; !c.dead && !c.awaiting && !(c.readDone && c.in.empty()); ++handled) {
        const size_t nl = c.in.find('\n', c.consumed);
        if (nl == std::string::npos) {
            if (c.buffered() > kMaxLineBytes) {
                send(c, errorReply(errc::kLineTooLong, "line longer than 65536 bytes; closing the connection"));
                c.in.clear();
                c.consumed = 0;
                c.readDone = true;
                c.closing = true;
            }
            break;
        }
        if (handled == kRequestsPerWake) {
            // The rest waits: the loop serves everyone else first.
            c.queued = true;
            pumpSource_.oneshot();
            break;
        }
        const size_t start = c.consumed;
        c.consumed = nl + 1;
        handleLine(c, std::string_view(c.in).substr(start, nl - start));
    }
    if (c.dead) return;
    if (c.consumed > 0 && (c.consumed == c.in.size() || c.consumed >= kMaxLineBytes)) {
        c.in.erase(0, c.consumed);
        c.consumed = 0;
    }
    flush(c);
}

void ControlServer::handleLine(Client& c, std::string_view line) {
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.find_first_not_of(" \t") == std::string_view::npos) return;  // blank lines are not requests
    if (line.size() > kMaxLineBytes) {
        send(c, errorReply(errc::kLineTooLong, "line longer than 65536 bytes; closing the connection"));
        c.readDone = true;
        c.closing = true;
        c.in.clear();
        c.consumed = 0;
        return;
    }
    ParseResult parsed = parseRequest(line);
    if (auto* e = std::get_if<ProtocolError>(&parsed)) {
        send(c, errorReply(*e));
        return;
    }
    const Request& request = std::get<Request>(parsed);
    RequestContext context;
    context.client = c.id;
    context.id = request.id;
    context.peer = c.peer;
    std::optional<nlohmann::json> reply;
    if (request.passedFd) {
        if (c.fds.empty()) {
            reply = errorReply(errc::kBadRequest, "'fd' is set but no descriptor came with the request");
        } else {
            context.fd = std::move(c.fds.front());
            c.fds.pop_front();
        }
    }
    if (reply) {
    } else if (isMutating(request.command) && !authorized(c.peer)) {
        reply = errorReply(errc::kPermissionDenied,
                           std::string("'") + toString(request.command) + "' needs root or the control group");
    } else if (request.command == Command::Subscribe) {
        c.subscribed = true;
        reply = okReply({{"subscribed", true}});
    } else {
        try {
            reply = handler_(request, context);
            if (!reply) {
                c.awaiting = true;
                return;
            }
        } catch (const std::exception& e) {
            reply = errorReply(errc::kFailed, e.what());
        }
    }
    if (request.id) (*reply)["id"] = *request.id;
    send(c, *reply);
}

void ControlServer::reply(uint64_t client, nlohmann::json j) {
    for (auto& c : clients_) {
        if (c->id != client) continue;
        if (c->dead || !c->awaiting) return;
        c->awaiting = false;
        send(*c, j);
        if (c->dead) return;
        c->lastActivityUsec = loop_.now();
        // Its waiting lines come next, through the pump like any leftover.
        if (c->hasLine()) {
            c->queued = true;
            pumpSource_.oneshot();
        }
        updateEvents(*c);
        return;
    }
}

void ControlServer::pump() {
    for (auto& c : clients_) {
        if (c->dead || !c->queued) continue;
        process(*c);
        if (!c->dead) updateEvents(*c);
    }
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

bool ControlServer::finished(const Client& c) const {
    return c.closing && c.out.empty() && !c.awaiting && !c.hasLine();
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
    if (!c.dead && finished(c)) kill(c);
}

void ControlServer::updateEvents(Client& c) {
    if (c.dead) return;
    if (finished(c)) {
        kill(c);
        return;
    }
    uint32_t events = 0;
    if (!c.readDone && c.buffered() < kInputCap) events |= EPOLLIN;
    if (!c.out.empty()) events |= EPOLLOUT;
    if (events == 0) {
        // Waiting for a deferred reply or the pump with nothing to read or
        // write: off, or a hang-up would wake the loop over and over.
        c.io.disable();
        return;
    }
    c.io.setIoEvents(events);
    c.io.enable();
}

void ControlServer::kill(Client& c) {
    if (c.dead) return;
    c.dead = true;
    --live_;
    // Stop its events now; the Source itself goes in sweep(), outside its
    // own callback.
    c.io.disable();
    sweepSource_.oneshot();
}

void ControlServer::sweep() {
    clients_.remove_if([](const std::unique_ptr<Client>& c) { return c->dead; });
}

void ControlServer::armIdleCheck() {
    if (!idleSource_) return;
    if (options_.idleTimeoutSec <= 0) {
        idleSource_.disable();
        return;
    }
    // Checked a few times per timeout: closed within 1.25 timeouts.
    const double period = std::clamp(options_.idleTimeoutSec / 4, 0.05, 5.0);
    idleSource_.setTime(loop_.now() + static_cast<uint64_t>(period * 1e6));
    idleSource_.oneshot();
}

void ControlServer::onIdleCheck() {
    const uint64_t now = loop_.now();
    const auto limit = static_cast<uint64_t>(options_.idleTimeoutSec * 1e6);
    for (auto& c : clients_) {
        // Subscribers listen by design; a client waiting for its reply is
        // not idle.
        if (c->dead || c->subscribed || c->awaiting || c->closing) continue;
        if (now - c->lastActivityUsec < limit) continue;
        char why[96];
        std::snprintf(why, sizeof why, "no request for %g s; closing the connection", options_.idleTimeoutSec);
        send(*c, errorReply(errc::kTimeout, why));
        c->readDone = true;
        c->closing = true;
        c->in.clear();
        c->consumed = 0;
        if (!c->dead) updateEvents(*c);
    }
    armIdleCheck();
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
