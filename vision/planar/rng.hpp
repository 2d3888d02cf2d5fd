// xoshiro128** (Blackman and Vigna): a small, fast integer generator with an
// explicit seed. The filter draws all its randomness from here, in integers,
// so the float and fixed-point builds see the same random stream.
#pragma once

#include <cstdint>

namespace keystone::vision {

class Xoshiro128 {
public:
    explicit Xoshiro128(uint64_t seed) { reseed(seed); }

    void reseed(uint64_t seed) {
        // SplitMix64 expands the seed into a state that is never all zero.
        for (auto& word : s_) {
            seed += 0x9e3779b97f4a7c15ULL;
            uint64_t z = seed;
            z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
            z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
            word = static_cast<uint32_t>((z ^ (z >> 31)) >> 32);
        }
    }

    uint32_t next() {
        const uint32_t result = rotl(s_[1] * 5, 7) * 9;
        const uint32_t t = s_[1] << 9;
        s_[2] ^= s_[0];
        s_[3] ^= s_[1];
        s_[1] ^= s_[2];
        s_[0] ^= s_[3];
        s_[2] ^= t;
        s_[3] = rotl(s_[3], 11);
        return result;
    }

    // Approximately standard normal, as a Q16.16 raw integer: the sum of
    // four 16-bit uniforms (Irwin-Hall, variance 4/12 of the unit range)
    // centred and scaled by sqrt(3). Tails end at +-3.46 sigma, which a
    // motion model does not miss.
    int32_t gaussianQ16() {
        const uint32_t a = next(), b = next();
        const int64_t sum = int64_t{a & 0xffff} + (a >> 16) + (b & 0xffff) + (b >> 16) - 2 * 65536 + 2;
        return static_cast<int32_t>((sum * 113512) >> 16);  // 113512 = sqrt(3) * 2^16
    }

    // Uniform in [0, 2^16) as a Q16.16 raw fraction of one.
    int32_t uniformQ16() { return static_cast<int32_t>(next() >> 16); }

private:
    static uint32_t rotl(uint32_t x, int k) { return (x << k) | (x >> (32 - k)); }
    uint32_t s_[4];
};

}  // namespace keystone::vision
