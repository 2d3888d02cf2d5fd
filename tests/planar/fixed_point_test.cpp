#include <gtest/gtest.h>

#include <cmath>

#include "vision/planar/fixed_point.hpp"
#include "vision/planar/rng.hpp"

namespace kv = keystone::vision;

TEST(FixedPoint, ArithmeticMatchesDoubleWithinResolution) {
    const double values[] = {0.0, 1.0, -1.0, 0.5, 3.14159, -2.71828, 123.456, -640.25, 1e-3, 7.0 / 3};
    const double eps = 1.0 / 65536;
    for (double a : values) {
        for (double b : values) {
            const kv::Q16 fa(a), fb(b);
            EXPECT_NEAR((fa + fb).toDouble(), a + b, 2 * eps);
            EXPECT_NEAR((fa - fb).toDouble(), a - b, 2 * eps);
            if (std::abs(a * b) < 30000) {
                EXPECT_NEAR((fa * fb).toDouble(), a * b, eps * (1 + std::abs(a) + std::abs(b)));
            }
            if (std::abs(b) > 0.01 && std::abs(a / b) < 30000) {
                EXPECT_NEAR((fa / fb).toDouble(), a / b, eps * (1 + std::abs(a / b) / std::abs(b) * 2 + 1 / std::abs(b)));
            }
        }
    }
}

TEST(FixedPoint, SaturatesInsteadOfWrapping) {
    const kv::Q16 big(30000.0);
    EXPECT_GT((big + big).toDouble(), 32767.0);
    EXPECT_LT((-big - big).toDouble(), -32767.0);
    EXPECT_GT((big * big).toDouble(), 32767.0);
    EXPECT_GT((kv::Q16(1.0) / kv::Q16(0.0)).toDouble(), 32767.0);
}

TEST(FixedPoint, RoundingAndFloor) {
    EXPECT_EQ(kv::Q16(2.5).floorInt(), 2);
    EXPECT_EQ(kv::Q16(-2.5).floorInt(), -3);
    EXPECT_EQ(kv::Q16(2.49).roundInt(), 2);
    EXPECT_EQ(kv::Q16(2.51).roundInt(), 3);
}

TEST(Xoshiro, DeterministicForASeedAndDifferentAcrossSeeds) {
    kv::Xoshiro128 a(42), b(42), c(43);
    bool differs = false;
    for (int i = 0; i < 100; ++i) {
        const uint32_t x = a.next();
        EXPECT_EQ(x, b.next());
        differs |= x != c.next();
    }
    EXPECT_TRUE(differs);
}

TEST(Xoshiro, GaussianHasUnitVarianceAndZeroMean) {
    kv::Xoshiro128 rng(7);
    const int n = 200000;
    double sum = 0, sum2 = 0;
    for (int i = 0; i < n; ++i) {
        const double g = rng.gaussianQ16() / 65536.0;
        sum += g;
        sum2 += g * g;
    }
    const double mean = sum / n, var = sum2 / n - mean * mean;
    EXPECT_NEAR(mean, 0.0, 0.01);
    EXPECT_NEAR(var, 1.0, 0.02);
}
