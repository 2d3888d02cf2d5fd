// Test patterns for alignment and for checking the warp by eye.
#pragma once

#include <opencv2/core.hpp>
#include <string_view>

namespace keystone::gl {

enum class TestPattern {
    ColourBars,    // SMPTE-style colour bars (75 % bars, castellations, pluge)
    Grid,          // 1-px white lines every `spacing` px, edges included
    Crosses,       // white crosses at the grid points
    Checkerboard,  // squares of `spacing` px, black at the top-left
    Solid,         // one colour
};

// "bars", "grid", "crosses", "checkerboard", "solid"; throws
// std::invalid_argument otherwise.
TestPattern parseTestPattern(std::string_view name);

struct PatternOptions {
    int spacing = 0;                         // px; 0: a sixteenth of the larger side
    cv::Scalar colour = cv::Scalar::all(255);  // BGR of Solid, and of Grid / Crosses lines
};

// The pattern as CV_8UC3 BGR; throws std::invalid_argument for an empty size.
cv::Mat makeTestPattern(TestPattern pattern, cv::Size size, const PatternOptions& options = {});

}  // namespace keystone::gl
