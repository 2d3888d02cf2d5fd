#include "sim/random.hpp"

#include <array>
#include <cmath>

namespace keystone::sim::detail {

namespace {

// Inverse of the standard normal CDF, by Newton's method on erfc: slow and
// exact, run once to fill the table.
double normalQuantile(double p) {
    double x = 0;
    for (int i = 0; i < 100; ++i) {
        const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
        const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * std::numbers::pi);
        const double step = (cdf - p) / pdf;
        x -= step;
        if (std::abs(step) < 1e-13) break;
    }
    return x;
}

}  // namespace

const float* GaussianNoise::table() {
    static const std::array<float, 65536> kTable = [] {
        std::array<float, 65536> t{};
        for (size_t i = 0; i < t.size(); ++i) t[i] = static_cast<float>(normalQuantile((static_cast<double>(i) + 0.5) / 65536.0));
        return t;
    }();
    return kTable.data();
}

}  // namespace keystone::sim::detail
