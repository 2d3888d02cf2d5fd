// Q-format fixed-point numbers for the particle filter core, so that the
// tracker runs on boards without a fast FPU (and so that its arithmetic is
// bit-exact across them). Fixed<F> holds value * 2^F in an int32_t;
// products and quotients go through int64_t with round-to-nearest.
// Q16.16 (Fixed<16>) covers +-32767 with a resolution of 1.5e-5: enough for
// pixels (< 2048), metres and normalised image coordinates alike.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

namespace keystone::vision {

template <int F>
class Fixed {
    static_assert(F > 0 && F < 31, "fraction bits");

public:
    static constexpr int kFractionBits = F;
    static constexpr int32_t kOne = int32_t{1} << F;

    constexpr Fixed() = default;
    constexpr explicit Fixed(double v) : raw_(saturate(std::llround(v * kOne))) {}
    constexpr explicit Fixed(int v) : raw_(saturate(int64_t{v} << F)) {}
    static constexpr Fixed fromRaw(int32_t raw) {
        Fixed f;
        f.raw_ = raw;
        return f;
    }

    constexpr int32_t raw() const { return raw_; }
    constexpr double toDouble() const { return static_cast<double>(raw_) / kOne; }
    // Floor to an integer (arithmetic shift rounds towards -infinity).
    constexpr int32_t floorInt() const { return raw_ >> F; }
    // Round to the nearest integer.
    constexpr int32_t roundInt() const { return (raw_ + (kOne >> 1)) >> F; }

    friend constexpr Fixed operator+(Fixed a, Fixed b) { return fromRaw(saturate(int64_t{a.raw_} + b.raw_)); }
    friend constexpr Fixed operator-(Fixed a, Fixed b) { return fromRaw(saturate(int64_t{a.raw_} - b.raw_)); }
    friend constexpr Fixed operator-(Fixed a) { return fromRaw(saturate(-int64_t{a.raw_})); }
    friend constexpr Fixed operator*(Fixed a, Fixed b) {
        const int64_t p = int64_t{a.raw_} * b.raw_;
        return fromRaw(saturate((p + (int64_t{1} << (F - 1))) >> F));
    }
    // Division by zero saturates to the largest magnitude of the numerator's
    // sign, which every caller treats as "behind the camera / off the image".
    friend constexpr Fixed operator/(Fixed a, Fixed b) {
        if (b.raw_ == 0) return fromRaw(a.raw_ >= 0 ? std::numeric_limits<int32_t>::max() : std::numeric_limits<int32_t>::min());
        const int64_t n = int64_t{a.raw_} * kOne;
        const int64_t half = (b.raw_ > 0 ? b.raw_ : -int64_t{b.raw_}) / 2;
        const int64_t q = ((n >= 0) == (b.raw_ > 0)) ? (n + (b.raw_ > 0 ? half : -half)) / b.raw_
                                                      : (n - (b.raw_ > 0 ? half : -half)) / b.raw_;
        return fromRaw(saturate(q));
    }
    Fixed& operator+=(Fixed o) { return *this = *this + o; }
    Fixed& operator-=(Fixed o) { return *this = *this - o; }
    Fixed& operator*=(Fixed o) { return *this = *this * o; }
    Fixed& operator/=(Fixed o) { return *this = *this / o; }

    friend constexpr bool operator<(Fixed a, Fixed b) { return a.raw_ < b.raw_; }
    friend constexpr bool operator>(Fixed a, Fixed b) { return a.raw_ > b.raw_; }
    friend constexpr bool operator<=(Fixed a, Fixed b) { return a.raw_ <= b.raw_; }
    friend constexpr bool operator>=(Fixed a, Fixed b) { return a.raw_ >= b.raw_; }
    friend constexpr bool operator==(Fixed a, Fixed b) { return a.raw_ == b.raw_; }
    friend constexpr bool operator!=(Fixed a, Fixed b) { return a.raw_ != b.raw_; }

private:
    static constexpr int32_t saturate(int64_t v) {
        if (v > std::numeric_limits<int32_t>::max()) return std::numeric_limits<int32_t>::max();
        if (v < std::numeric_limits<int32_t>::min()) return std::numeric_limits<int32_t>::min();
        return static_cast<int32_t>(v);
    }

    int32_t raw_ = 0;
};

using Q16 = Fixed<16>;

// Conversions and the few operations the filter needs, uniform over float,
// double and Fixed so that templates read the same for all of them.
template <typename S>
struct ScalarTraits {
    static S from(double v) { return static_cast<S>(v); }
    static double toDouble(S v) { return static_cast<double>(v); }
    static int floorInt(S v) { return static_cast<int>(std::floor(v)); }
    // A zero-mean, unit-variance Q16.16 raw integer as the scalar.
    static S fromQ16Raw(int32_t raw) { return static_cast<S>(raw) * static_cast<S>(1.0 / 65536.0); }
};

template <int F>
struct ScalarTraits<Fixed<F>> {
    using S = Fixed<F>;
    static S from(double v) { return S(v); }
    static double toDouble(S v) { return v.toDouble(); }
    static int floorInt(S v) { return v.floorInt(); }
    static S fromQ16Raw(int32_t raw) {
        if constexpr (F >= 16) return S::fromRaw(raw << (F - 16));
        else return S::fromRaw(raw >> (16 - F));
    }
};

}  // namespace keystone::vision
