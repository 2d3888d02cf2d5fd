// The control socket (CONVENTIONS.md, "Control socket"): a Unix stream
// socket, one JSON object per line each way. Every client is non-blocking
// and bounded, so no client can stall the loop or starve the others:
//
// - a line longer than 64 KiB is answered and the connection closed; a
//   client whose unread replies pile up past the output limit is dropped;
// - at most a few requests of one client are handled per wake-up, the rest
//   wait in its buffer (a deferred event picks them up after whatever else
//   was ready); while a request of a client is
//   being done off the loop (a deferred reply), its later lines wait, so
//   replies keep their order and one client has one job in flight;
// - clients that have hung up are reaped before a newcomer is refused; clients are limited in all
//   and per uid, with slots kept for root and the daemon's own user;
// - a silent connection is closed after the idle timeout;
// - when descriptors run out (EMFILE, ENFILE) the listening socket is
//   left alone for a back-off interval instead of spinning on accept4.
//
// A request may carry a file descriptor (SCM_RIGHTS): a request with
// "fd": true takes the oldest descriptor that came with its client's bytes.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <deque>
#include <functional>
#include <list>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "daemon/event_loop.hpp"
#include "daemon/protocol.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::daemon {

// Who is on the other end (SO_PEERCRED, SO_PEERGROUPS).
struct PeerCredentials {
    pid_t pid = 0;
    uid_t uid = static_cast<uid_t>(-1);
    gid_t gid = static_cast<gid_t>(-1);
    std::vector<gid_t> groups;  // supplementary groups, when the kernel tells

    // Root or the daemon's own user: may name paths, and has the kept slots.
    bool privileged() const;
};

struct ControlServerOptions {
    std::string path;
    int maxClients = 16;           // for everyone but root and the daemon's user
    int maxClientsPerUid = 8;      // likewise
    int reservedSlots = 2;         // beyond maxClients, for root and the daemon's user
    double idleTimeoutSec = 60;    // a client silent this long is closed (0: never); subscribers are not
    size_t maxOutputBytes = 256 * 1024;  // unread replies and events per client
    // Besides root and the daemon's own user, members of this group may
    // send mutating commands; it also owns the socket file (mode 0660).
    std::optional<gid_t> controlGroup;
};

// What the handler knows of a request besides its JSON.
struct RequestContext {
    uint64_t client = 0;  // for reply()
    std::optional<nlohmann::json> id;
    PeerCredentials peer;
    drivers::UniqueFd fd;  // the passed descriptor, for a request with "fd": true
};

class ControlServer {
public:
    // Answers one request; the server has already checked permissions and
    // handles "subscribe" itself. A reply now, or nullopt: the handler
    // answers later with reply(context.client, ...) (exactly once; a client
    // gone meanwhile is skipped). May throw: the client then gets a
    // "failed" error reply.
    using Handler = std::function<std::optional<nlohmann::json>(const Request&, RequestContext&)>;

    // Listens on the socket systemd passed (socket activation) or binds
    // `options.path`, replacing a stale socket file but refusing to take
    // over one a live daemon answers on. Throws std::runtime_error naming
    // the path.
    ControlServer(EventLoop& loop, ControlServerOptions options, Handler handler);
    ~ControlServer();
    ControlServer(const ControlServer&) = delete;
    ControlServer& operator=(const ControlServer&) = delete;

    // The deferred reply to the request of `client` the handler put off;
    // its "id" is added here. The client's waiting lines are handled next.
    void reply(uint64_t client, nlohmann::json reply);
    // Sends an event line to every subscribed client.
    void broadcast(const nlohmann::json& event);
    size_t clientCount() const { return live_; }
    const std::string& path() const { return options_.path; }
    void setMaxClients(int n) { options_.maxClients = n; }
    void setMaxClientsPerUid(int n) { options_.maxClientsPerUid = n; }
    void setIdleTimeout(double seconds);
    void setControlGroup(std::optional<gid_t> group);

    bool authorized(const PeerCredentials& peer) const;

private:
    struct Client;
    void bindSocket();
    void onAccept();
    bool admit(const PeerCredentials& peer, std::string* why);
    void reapHungUp();
    void onClientEvent(Client& c, uint32_t revents);
    void readFrom(Client& c);
    void process(Client& c);
    void handleLine(Client& c, std::string_view line);
    void send(Client& c, const nlohmann::json& j);
    void flush(Client& c);
    void updateEvents(Client& c);
    bool finished(const Client& c) const;
    void kill(Client& c);
    void sweep();
    void pump();
    void onIdleCheck();
    void armIdleCheck();

    EventLoop& loop_;
    ControlServerOptions options_;
    Handler handler_;
    drivers::UniqueFd listenFd_;
    bool ownSocketFile_ = false;  // we bound it, so we remove it
    Source listenSource_;
    Source acceptBackoff_;        // re-enables listenSource_ after EMFILE
    bool descriptorsLogged_ = false;
    Source sweepSource_;
    Source pumpSource_;
    Source idleSource_;
    std::list<std::unique_ptr<Client>> clients_;
    size_t live_ = 0;
    uint64_t nextClientId_ = 1;
};

}  // namespace keystone::daemon
