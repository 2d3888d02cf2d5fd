// The control socket (CONVENTIONS.md, "Control socket"): a Unix stream
// socket, one JSON object per line each way. Every client is non-blocking
// and bounded: a line longer than 64 KiB is answered and the connection
// closed, a client whose unread replies pile up past the output limit is
// dropped, and clients beyond the maximum are turned away, so no client can
// stall the loop or starve the others.
#pragma once

#include <sys/types.h>

#include <cstdint>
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
};

struct ControlServerOptions {
    std::string path;
    int maxClients = 16;
    size_t maxOutputBytes = 256 * 1024;  // unread replies and events per client
    // Besides root and the daemon's own user, members of this group may
    // send mutating commands; it also owns the socket file (mode 0660).
    std::optional<gid_t> controlGroup;
};

class ControlServer {
public:
    // Answers one request; the server has already checked permissions and
    // handles "subscribe" itself. May throw: the client then gets a
    // "failed" error reply.
    using Handler = std::function<nlohmann::json(const Request&)>;

    // Listens on the socket systemd passed (socket activation) or binds
    // `options.path`, replacing a stale socket file but refusing to take
    // over one a live daemon answers on. Throws std::runtime_error naming
    // the path.
    ControlServer(EventLoop& loop, ControlServerOptions options, Handler handler);
    ~ControlServer();
    ControlServer(const ControlServer&) = delete;
    ControlServer& operator=(const ControlServer&) = delete;

    // Sends an event line to every subscribed client.
    void broadcast(const nlohmann::json& event);
    size_t clientCount() const { return clients_.size(); }
    const std::string& path() const { return options_.path; }
    void setMaxClients(int n) { options_.maxClients = n; }
    void setControlGroup(std::optional<gid_t> group);

    bool authorized(const PeerCredentials& peer) const;

private:
    struct Client;
    void bindSocket();
    void onAccept();
    void onClientEvent(Client& c, uint32_t revents);
    void readFrom(Client& c);
    void handleLine(Client& c, std::string_view line);
    void send(Client& c, const nlohmann::json& j);
    void flush(Client& c);
    void updateEvents(Client& c);
    void kill(Client& c);
    void sweep();

    EventLoop& loop_;
    ControlServerOptions options_;
    Handler handler_;
    drivers::UniqueFd listenFd_;
    bool ownSocketFile_ = false;  // we bound it, so we remove it
    Source listenSource_;
    Source sweepSource_;
    std::list<std::unique_ptr<Client>> clients_;
    uint64_t nextClientId_ = 1;
};

}  // namespace keystone::daemon
