#include "drivers/kms_choice.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace keystone::drivers::kms {

namespace {

std::string modeText(const Mode& m) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%dx%d%s@%.2f", m.width, m.height, m.interlaced ? "i" : "", m.refreshHz);
    return buf;
}

std::string requestText(const ModeRequest& r) {
    std::string s = std::to_string(r.width) + "x" + std::to_string(r.height);
    if (r.refreshHz) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "@%g", *r.refreshHz);
        s += buf;
    }
    return s;
}

template <typename T, typename F>
std::string joined(const std::vector<T>& items, F text) {
    std::string s;
    for (const auto& item : items) s += (s.empty() ? "" : ", ") + text(item);
    return s.empty() ? "none" : s;
}

bool usable(const Connector& c, bool configured) {
    if (c.status == ConnectorStatus::Connected) return true;
    return configured && c.status == ConnectorStatus::Unknown && !c.modes.empty();
}

// "card1" and "/dev/dri/card1" name the same card.
bool namesCard(const std::string& wanted, const Card& card) {
    if (wanted == card.path) return true;
    const auto slash = card.path.rfind('/');
    return wanted == (slash == std::string::npos ? card.path : card.path.substr(slash + 1));
}

std::variant<std::size_t, ChoiceError> chooseConnector(const Card& card, const std::string& wanted) {
    if (!wanted.empty()) {
        for (std::size_t i = 0; i < card.connectors.size(); ++i) {
            const Connector& c = card.connectors[i];
            if (c.name != wanted) continue;
            if (!usable(c, true))
                return ChoiceError{"connector " + wanted + " on " + card.path + " is " + toString(c.status)};
            if (c.modes.empty()) return ChoiceError{"connector " + wanted + " on " + card.path + " has no modes"};
            return i;
        }
        return ChoiceError{"no connector " + wanted + " on " + card.path + " (it has " +
                           joined(card.connectors, [](const Connector& c) { return c.name; }) + ")"};
    }
    for (std::size_t i = 0; i < card.connectors.size(); ++i)
        if (usable(card.connectors[i], false) && !card.connectors[i].modes.empty()) return i;
    return ChoiceError{"no connected connector on " + card.path + " (" +
                       joined(card.connectors,
                              [](const Connector& c) { return c.name + " " + toString(c.status); }) +
                       ")"};
}

std::variant<std::size_t, ChoiceError> chooseMode(const Card& card, const Connector& c,
                                                  const std::optional<ModeRequest>& wanted) {
    if (!wanted) {
        for (std::size_t i = 0; i < c.modes.size(); ++i)
            if (c.modes[i].preferred) return i;
        // No preferred mode (no EDID): drivers list their best mode first.
        return std::size_t{0};
    }
    std::optional<std::size_t> best;
    double bestScore = 0;
    for (std::size_t i = 0; i < c.modes.size(); ++i) {
        const Mode& m = c.modes[i];
        if (m.width != wanted->width || m.height != wanted->height) continue;
        // Within one size: the refresh asked for (nearest, 59.94 for 60 is
        // fine, 50 is not), else the display's preferred mode if it has that
        // size (a faster one may need a pixel clock the board cannot make),
        // else the highest refresh; progressive wins a tie.
        double score;
        if (wanted->refreshHz) {
            const double off = std::abs(m.refreshHz - *wanted->refreshHz);
            if (off > 0.5) continue;
            score = -off;
        } else {
            score = m.refreshHz + (m.preferred ? 1000 : 0);
        }
        if (m.interlaced) score -= 10000;
        if (!best || score > bestScore) {
            best = i;
            bestScore = score;
        }
    }
    if (best) return *best;
    return ChoiceError{"connector " + c.name + " on " + card.path + " has no mode " + requestText(*wanted) +
                       " (modes: " + joined(c.modes, modeText) + ")"};
}

std::optional<uint32_t> scanoutFormat(const Plane& p) {
    for (uint32_t f : {kXrgb8888, kArgb8888})
        for (uint32_t have : p.formats)
            if (have == f) return f;
    return std::nullopt;
}

PlaneType wantedType(PlaneRequest r) { return r == PlaneRequest::Primary ? PlaneType::Primary : PlaneType::Overlay; }

}  // namespace

std::optional<ModeRequest> parseModeRequest(std::string_view text) {
    ModeRequest r;
    const char* p = text.data();
    const char* end = text.data() + text.size();
    auto number = [&](int* out) {
        const auto res = std::from_chars(p, end, *out);
        if (res.ec != std::errc{} || res.ptr == p) return false;
        p = res.ptr;
        return true;
    };
    if (!number(&r.width) || p == end || *p++ != 'x' || !number(&r.height)) return std::nullopt;
    if (r.width <= 0 || r.height <= 0) return std::nullopt;
    if (p == end) return r;
    if (*p++ != '@' || p == end) return std::nullopt;
    // from_chars for double is in GCC 11+; the grammar is digits[.digits].
    double hz = 0;
    int digits = 0;
    while (p != end && *p >= '0' && *p <= '9') hz = hz * 10 + (*p++ - '0'), ++digits;
    if (p != end && *p == '.') {
        ++p;
        for (double scale = 0.1; p != end && *p >= '0' && *p <= '9'; scale /= 10) hz += (*p++ - '0') * scale, ++digits;
    }
    if (p != end || digits == 0 || hz <= 0) return std::nullopt;
    r.refreshHz = hz;
    return r;
}

ChoiceResult chooseOnCard(const Card& card, const DisplayRequest& request) {
    if (!card.modesetting) return ChoiceError{card.path + " has no mode-setting resources (a render-only GPU)"};
    if (!card.atomic) return ChoiceError{card.path + " does not support atomic mode setting"};
    const auto connector = chooseConnector(card, request.connector);
    if (const auto* e = std::get_if<ChoiceError>(&connector)) return *e;
    DisplayChoice choice;
    choice.connector = std::get<std::size_t>(connector);
    const Connector& conn = card.connectors[choice.connector];

    const auto mode = chooseMode(card, conn, request.mode);
    if (const auto* e = std::get_if<ChoiceError>(&mode)) return *e;
    choice.mode = std::get<std::size_t>(mode);

    // CRTCs the connector's encoders can drive, the current one first.
    uint32_t reachable = 0;
    int current = -1;
    for (uint32_t id : conn.encoders)
        if (const Encoder* e = card.encoder(id)) {
            reachable |= e->possibleCrtcs;
            if (id == conn.currentEncoder && e->currentCrtc) current = card.crtcIndex(e->currentCrtc);
        }
    std::vector<std::size_t> order;
    if (current >= 0 && (reachable >> current & 1u)) order.push_back(static_cast<std::size_t>(current));
    for (std::size_t i = 0; i < card.crtcs.size() && i < 32; ++i)
        if ((reachable >> i & 1u) && static_cast<int>(i) != current) order.push_back(i);
    if (order.empty()) return ChoiceError{"no CRTC on " + card.path + " can drive connector " + conn.name};

    const PlaneType type = wantedType(request.plane);
    std::string seen;  // planes of the right type, with their formats, for the error
    for (std::size_t crtc : order) {
        for (std::size_t i = 0; i < card.planes.size(); ++i) {
            const Plane& p = card.planes[i];
            if (p.type != type || !(p.possibleCrtcs >> crtc & 1u)) continue;
            const auto format = scanoutFormat(p);
            if (!format) {
                seen += (seen.empty() ? "" : "; ") + std::to_string(p.id) + ": " +
                        joined(p.formats, fourccName);
                continue;
            }
            choice.crtc = crtc;
            choice.plane = i;
            choice.format = *format;
            if (p.inFormats)
                if (const auto it = p.modifiers.find(*format); it != p.modifiers.end()) choice.modifiers = it->second;
            return choice;
        }
    }
    return ChoiceError{"no " + std::string(toString(type)) + " plane for connector " + conn.name + " on " +
                       card.path + " scans out XR24 or AR24 (" +
                       (seen.empty() ? std::string("there is no ") + toString(type) + " plane on its CRTCs"
                                     : "formats of plane " + seen) +
                       ")"};
}

ChoiceResult chooseDisplay(const std::vector<Card>& cards, const DisplayRequest& request) {
    if (cards.empty()) return ChoiceError{"no DRM devices (/dev/dri/card*)"};
    if (!request.card.empty()) {
        for (std::size_t i = 0; i < cards.size(); ++i) {
            if (!namesCard(request.card, cards[i])) continue;
            ChoiceResult r = chooseOnCard(cards[i], request);
            if (auto* c = std::get_if<DisplayChoice>(&r)) c->card = i;
            return r;
        }
        return ChoiceError{"no DRM device " + request.card + " (there are " +
                           joined(cards, [](const Card& c) { return c.path; }) + ")"};
    }
    // The first card that works; if none does, the error of the first that
    // has a connected connector says more than "nothing connected".
    std::optional<ChoiceError> first;
    for (std::size_t i = 0; i < cards.size(); ++i) {
        const Card& card = cards[i];
        bool connected = false;
        for (const auto& c : card.connectors) connected = connected || c.status == ConnectorStatus::Connected;
        if (!card.modesetting || (!connected && request.connector.empty())) continue;
        ChoiceResult r = chooseOnCard(card, request);
        if (auto* c = std::get_if<DisplayChoice>(&r)) {
            c->card = i;
            return r;
        }
        if (!first) first = std::get<ChoiceError>(r);
    }
    if (first) return *first;
    std::string all;
    for (const Card& card : cards) {
        all += (all.empty() ? "" : "; ") + card.path + ": ";
        all += card.modesetting ? joined(card.connectors,
                                         [](const Connector& c) { return c.name + " " + toString(c.status); })
                                : std::string("render only");
    }
    return ChoiceError{"no connected display (" + all + ")"};
}

std::string describeChoice(const std::vector<Card>& cards, const DisplayChoice& choice) {
    const Card& card = cards.at(choice.card);
    const Connector& conn = card.connectors.at(choice.connector);
    const Plane& plane = card.planes.at(choice.plane);
    return card.path + " " + conn.name + " " + modeText(conn.modes.at(choice.mode)) + " on CRTC " +
           std::to_string(card.crtcs.at(choice.crtc).id) + ", " + toString(plane.type) + " plane " +
           std::to_string(plane.id) + " " + fourccName(choice.format) +
           (choice.modifiers.empty() ? "" : " (" + std::to_string(choice.modifiers.size()) + " modifiers)");
}

}  // namespace keystone::drivers::kms
