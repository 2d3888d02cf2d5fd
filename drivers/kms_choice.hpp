// Which card, connector, mode, CRTC and plane the KMS display uses: a pure
// function of the devices' descriptions (kms_model.hpp) and the [display]
// configuration, so every rule is tested without hardware.
//
// The rules, in order:
//  - card: the configured one ("card1" or "/dev/dri/card1"), else the first
//    card (in path order) with a connected connector. Render-only nodes
//    (no mode-setting resources) are skipped.
//  - connector: the configured name ("HDMI-A-1"), else the first connected
//    one. A configured connector whose status is "unknown" is accepted when
//    it has modes (composite outputs report no hot-plug state).
//  - mode: the configured WxH[@Hz] (the closest refresh among that size;
//    without @Hz the preferred mode where it has that size, else the
//    highest refresh; progressive before interlaced), else the connector's
//    preferred mode, else its first one.
//  - CRTC: one an encoder of the connector can drive, the one driving it
//    now first (no needless re-routing), that has a suitable plane.
//  - plane: of the configured type (primary, or overlay) on that CRTC,
//    scanning out XRGB8888, else ARGB8888 (the renderer writes alpha 1).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "drivers/kms_model.hpp"

namespace keystone::drivers::kms {

struct ModeRequest {
    int width = 0;
    int height = 0;
    std::optional<double> refreshHz;
    bool operator==(const ModeRequest&) const = default;
};

// "1920x1080" or "1920x1080@60" (or @59.94); nullopt when malformed.
std::optional<ModeRequest> parseModeRequest(std::string_view text);

enum class PlaneRequest { Primary, Overlay };

struct DisplayRequest {
    std::string card;       // empty: the first card with a connected connector
    std::string connector;  // empty: the first connected connector
    std::optional<ModeRequest> mode;  // empty: the preferred mode
    PlaneRequest plane = PlaneRequest::Primary;
};

struct DisplayChoice {
    std::size_t card = 0;       // index into the cards given
    std::size_t connector = 0;  // index into that card's connectors
    std::size_t mode = 0;       // index into that connector's modes
    std::size_t crtc = 0;       // index into the card's crtcs
    std::size_t plane = 0;      // index into the card's planes
    uint32_t format = kXrgb8888;
    // The modifiers the plane takes for `format` (from IN_FORMATS); empty:
    // implicit modifiers only.
    std::vector<uint64_t> modifiers;
};

struct ChoiceError {
    std::string message;  // says what is missing and what there is
};

using ChoiceResult = std::variant<DisplayChoice, ChoiceError>;

// Chooses among all cards (`cards` in path order).
ChoiceResult chooseDisplay(const std::vector<Card>& cards, const DisplayRequest& request);
// Chooses on one card (the card index of the result is 0).
ChoiceResult chooseOnCard(const Card& card, const DisplayRequest& request);

// "HDMI-A-1 1920x1080@60.00 on CRTC 99, primary plane 77 XR24" for logs.
std::string describeChoice(const std::vector<Card>& cards, const DisplayChoice& choice);

}  // namespace keystone::drivers::kms
