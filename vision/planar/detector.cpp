#include "vision/planar/detector.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace keystone::vision {

namespace {

// A line as a unit normal and offset: n . x = rho, with its edge support.
struct Line {
    Eigen::Vector2d n = Eigen::Vector2d::UnitX();
    double rho = 0;
    double support = 0;
    double angle = 0;  // of the normal, [0, pi)
};

double angleDiff(double a, double b) {
    double d = std::abs(a - b);
    return std::min(d, std::numbers::pi - d);
}

std::vector<Line> mergeSegments(const std::vector<cv::Vec4i>& segments, int maxLines) {
    std::vector<std::pair<double, cv::Vec4i>> bylen;
    for (const auto& s : segments) bylen.emplace_back(std::hypot(s[2] - s[0], s[3] - s[1]), s);
    std::sort(bylen.begin(), bylen.end(), [](const auto& a, const auto& b) { return a.first > b.first; });

    struct Cluster {
        Line line;
        Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
        Eigen::Vector2d sum = Eigen::Vector2d::Zero();
        double weight = 0;
    };
    std::vector<Cluster> clusters;
    for (const auto& [len, s] : bylen) {
        const Eigen::Vector2d a(s[0], s[1]), b(s[2], s[3]);
        const Eigen::Vector2d dir = (b - a) / len;
        Eigen::Vector2d n(-dir.y(), dir.x());
        double angle = std::atan2(n.y(), n.x());
        if (angle < 0) {
            angle += std::numbers::pi;
            n = -n;
        }
        if (angle >= std::numbers::pi) angle -= std::numbers::pi;
        const double rho = n.dot(0.5 * (a + b));
        Cluster* match = nullptr;
        for (auto& c : clusters) {
            if (angleDiff(c.line.angle, angle) < 3.0 * std::numbers::pi / 180 &&
                std::abs(c.line.n.dot(a) - c.line.rho) < 2.5 && std::abs(c.line.n.dot(b) - c.line.rho) < 2.5) {
                match = &c;
                break;
            }
        }
        if (!match) {
            clusters.push_back({});
            match = &clusters.back();
            match->line = {n, rho, 0, angle};
        }
        // Accumulate both end points weighted by length, refit by PCA.
        for (const auto& p : {a, b}) {
            match->sum += len * p;
            match->scatter += len * p * p.transpose();
            match->weight += len;
        }
        match->line.support += len;
        const Eigen::Vector2d mean = match->sum / match->weight;
        const Eigen::Matrix2d cov = match->scatter / match->weight - mean * mean.transpose();
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
        Eigen::Vector2d nn = es.eigenvectors().col(0);
        if (nn.dot(match->line.n) < 0) nn = -nn;
        match->line.n = nn;
        match->line.rho = nn.dot(mean);
        match->line.angle = std::fmod(std::atan2(nn.y(), nn.x()) + std::numbers::pi, std::numbers::pi);
    }
    std::sort(clusters.begin(), clusters.end(),
              [](const Cluster& a, const Cluster& b) { return a.line.support > b.line.support; });
    std::vector<Line> lines;
    for (const auto& c : clusters) {
        if (static_cast<int>(lines.size()) >= maxLines) break;
        lines.push_back(c.line);
    }
    return lines;
}

bool intersect(const Line& a, const Line& b, Eigen::Vector2d* p) {
    Eigen::Matrix2d A;
    A << a.n.transpose(), b.n.transpose();
    const double det = A.determinant();
    if (std::abs(det) < 1e-6) return false;
    *p = A.inverse() * Eigen::Vector2d(a.rho, b.rho);
    return true;
}

uint8_t at(const cv::Mat& m, const Eigen::Vector2d& p) {
    const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
    if (x < 0 || y < 0 || x >= m.cols || y >= m.rows) return 0;
    return m.at<uint8_t>(y, x);
}

// Orders four points as TL TR BR BL, as the camera sees them: projector and
// camera are mounted upright together, so the projector's top-left corner
// is the camera's top-left one.
Quad2 orderCorners(const std::array<Eigen::Vector2d, 4>& p) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& x : p) c += x / 4;
    std::array<Eigen::Vector2d, 4> s = p;
    std::sort(s.begin(), s.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
        return std::atan2(a.y() - c.y(), a.x() - c.x()) < std::atan2(b.y() - c.y(), b.x() - c.x());
    });
    // atan2 order with y down: from -pi (left) through -pi/2 (top) ... ;
    // rotate so that the first is the corner with the smallest x + y.
    int first = 0;
    for (int i = 1; i < 4; ++i)
        if (s[static_cast<size_t>(i)].sum() < s[static_cast<size_t>(first)].sum()) first = i;
    Quad2 q;
    for (int i = 0; i < 4; ++i) q[static_cast<size_t>(i)] = s[static_cast<size_t>((first + i) % 4)];
    return q;
}

struct Evaluation {
    bool valid = false;
    double score = 0;
};

Evaluation evaluate(const Quad2& q, const cv::Mat& dilated, const cv::Mat& chroma, const DetectorConfig& cfg) {
    Evaluation e;
    const double minSide = cfg.minSideFraction * std::min(dilated.cols, dilated.rows);
    double len[4];
    for (int i = 0; i < 4; ++i) {
        len[i] = (q[static_cast<size_t>((i + 1) % 4)] - q[static_cast<size_t>(i)]).norm();
        if (len[i] < minSide) return e;
    }
    if (std::min(len[0], len[2]) < cfg.minOppositeRatio * std::max(len[0], len[2])) return e;
    if (std::min(len[1], len[3]) < cfg.minOppositeRatio * std::max(len[1], len[3])) return e;
    // Convex with every angle in range.
    double crossSign = 0;
    for (int i = 0; i < 4; ++i) {
        const Eigen::Vector2d a = q[static_cast<size_t>((i + 3) % 4)] - q[static_cast<size_t>(i)];
        const Eigen::Vector2d b = q[static_cast<size_t>((i + 1) % 4)] - q[static_cast<size_t>(i)];
        const double angle = std::acos(std::clamp(a.dot(b) / (a.norm() * b.norm()), -1.0, 1.0)) * 180 / std::numbers::pi;
        if (angle < cfg.minAngleDeg || angle > cfg.maxAngleDeg) return e;
        const double cross = a.x() * b.y() - a.y() * b.x();
        if (crossSign == 0) crossSign = cross;
        else if (cross * crossSign <= 0) return e;
    }
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (const auto& p : q) centre += p / 4;
    if (std::abs(centre.x() - dilated.cols / 2.0) > cfg.maxCentreOffset * dilated.cols ||
        std::abs(centre.y() - dilated.rows / 2.0) > cfg.maxCentreOffset * dilated.rows)
        return e;
    double overlapSum = 0, greenSum = 0;
    for (int i = 0; i < 4; ++i) {
        const Eigen::Vector2d a = q[static_cast<size_t>(i)], b = q[static_cast<size_t>((i + 1) % 4)];
        const Eigen::Vector2d dir = (b - a).normalized();
        Eigen::Vector2d outward(dir.y(), -dir.x());
        if ((0.5 * (a + b) + outward - centre).norm() < (0.5 * (a + b) - centre).norm()) outward = -outward;
        const int n = std::max(8, static_cast<int>(len[i] / 2));
        int on = 0, green = 0;
        for (int k = 0; k < n; ++k) {
            const Eigen::Vector2d p = a + (b - a) * ((k + 0.5) / n);
            on += at(dilated, p) != 0;
            // A thin band is a ridge whose centre line the Hough line may
            // follow: green is taken as the most along the band's width
            // inside, and compared with the wall just beyond the band.
            const double across = std::min(2.0, cfg.bandPx);
            const int in = std::max({at(chroma, p - 0.5 * outward), at(chroma, p - 0.5 * across * outward),
                                     at(chroma, p - across * outward)});
            const int out = at(chroma, p + std::max(2.0, 0.5 * cfg.bandPx + 1.5) * outward);
            green += in > out + 20;
        }
        const double overlap = static_cast<double>(on) / n, greenFraction = static_cast<double>(green) / n;
        if (overlap < cfg.minOverlap || greenFraction < cfg.minGreenFraction) return e;
        overlapSum += overlap;
        greenSum += greenFraction;
    }
    e.valid = true;
    e.score = overlapSum / 4 + greenSum / 4;
    return e;
}

}  // namespace

std::optional<Detection> detectGreenFrame(const cv::Mat& edges, const cv::Mat& dilated, const cv::Mat& chroma,
                                          double scale, const DetectorConfig& cfg) {
    auto c = detectGreenFrameCandidates(edges, dilated, chroma, scale, cfg, 1);
    if (c.empty()) return std::nullopt;
    return c.front();
}

std::vector<GreenLine> detectGreenLines(const cv::Mat& edges, double scale, const DetectorConfig& cfg) {
    std::vector<cv::Vec4i> segments;
    const double minLen = cfg.minSideFraction * std::min(edges.cols, edges.rows) * 0.5;
    cv::HoughLinesP(edges, segments, 1, std::numbers::pi / 180, cfg.houghThreshold, minLen, 4);
    std::vector<GreenLine> out;
    for (const Line& l : mergeSegments(segments, cfg.maxLines)) {
        // Map coordinates x_m = (x + 0.5) scale - 0.5 (pixel centres):
        // n . x_m = rho becomes n . x = (rho - (0.5 scale - 0.5) (n_x + n_y)) / scale.
        GreenLine g;
        g.n = l.n;
        g.rho = (l.rho - (0.5 * scale - 0.5) * (l.n.x() + l.n.y())) / scale;
        g.support = l.support;
        out.push_back(g);
    }
    return out;
}

std::vector<Detection> detectGreenFrameCandidates(const cv::Mat& edges, const cv::Mat& dilated, const cv::Mat& chroma,
                                                  double scale, const DetectorConfig& cfg, int maxCandidates) {
    std::vector<cv::Vec4i> segments;
    const double minLen = cfg.minSideFraction * std::min(edges.cols, edges.rows) * 0.5;
    cv::HoughLinesP(edges, segments, 1, std::numbers::pi / 180, cfg.houghThreshold, minLen, 4);
    const std::vector<Line> lines = mergeSegments(segments, cfg.maxLines);
    const int n = static_cast<int>(lines.size());
    std::vector<Detection> best;
    auto same = [](const Detection& a, const Detection& b) {
        for (size_t c = 0; c < 4; ++c)
            if ((a.corners[c] - b.corners[c]).norm() > 4.0) return false;
        return true;
    };
    // Every four lines, each of the three ways to pair them into opposite sides.
    for (int i = 0; i < n; ++i)
        for (int j = i + 1; j < n; ++j)
            for (int k = j + 1; k < n; ++k)
                for (int l = k + 1; l < n; ++l) {
                    const int idx[4] = {i, j, k, l};
                    static constexpr int pairings[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
                    for (const auto& pr : pairings) {
                        const Line& a1 = lines[static_cast<size_t>(idx[pr[0]])];
                        const Line& a2 = lines[static_cast<size_t>(idx[pr[1]])];
                        const Line& b1 = lines[static_cast<size_t>(idx[pr[2]])];
                        const Line& b2 = lines[static_cast<size_t>(idx[pr[3]])];
                        // Opposite sides within 30 degrees of parallel, adjacent
                        // ones clearly not.
                        if (angleDiff(a1.angle, a2.angle) > std::numbers::pi / 6 ||
                            angleDiff(b1.angle, b2.angle) > std::numbers::pi / 6 ||
                            angleDiff(a1.angle, b1.angle) < std::numbers::pi / 6)
                            continue;
                        std::array<Eigen::Vector2d, 4> p;
                        if (!intersect(a1, b1, &p[0]) || !intersect(b1, a2, &p[1]) || !intersect(a2, b2, &p[2]) ||
                            !intersect(b2, a1, &p[3]))
                            continue;
                        const Quad2 q = orderCorners(p);
                        const Evaluation e = evaluate(q, dilated, chroma, cfg);
                        if (!e.valid) continue;
                        double area = 0;
                        for (int c = 0; c < 4; ++c) {
                            const auto& u = q[static_cast<size_t>(c)];
                            const auto& v = q[static_cast<size_t>((c + 1) % 4)];
                            area += u.x() * v.y() - u.y() * v.x();
                        }
                        // Prefer the best-supported, then the largest (outer) quad.
                        const double score = e.score + 0.1 * std::abs(area) / (edges.cols * edges.rows);
                        Detection d;
                        for (int c = 0; c < 4; ++c)
                            d.corners[static_cast<size_t>(c)] = (q[static_cast<size_t>(c)].array() + 0.5) / scale - 0.5;
                        d.score = score;
                        auto twin = std::find_if(best.begin(), best.end(), [&](const Detection& b) { return same(b, d); });
                        if (twin != best.end()) {
                            if (twin->score < score) *twin = d;
                        } else {
                            best.push_back(d);
                        }
                        std::sort(best.begin(), best.end(),
                                  [](const Detection& a, const Detection& b) { return a.score > b.score; });
                        if (static_cast<int>(best.size()) > maxCandidates) best.resize(static_cast<size_t>(maxCandidates));
                    }
                }
    return best;
}

}  // namespace keystone::vision
