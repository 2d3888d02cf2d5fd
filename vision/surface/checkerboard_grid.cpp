// The grid: Delaunay triangulation of the corner candidates, edge filtering,
// and the labelling of the grid graph by growing from its most regular quad.
//
// Among the Delaunay edges, those between adjacent corners of the board run
// along a square's side: one side of them dark, the other bright. A quad's
// diagonal runs through one square (alike on both sides), an edge to a
// stray candidate or across the background is too long against the
// neighbourhood's median. What remains is the board's grid graph; labels
// grow from the most regular quad, each step along the local lattice
// directions, which follow the board as it bends.
#include <algorithm>
#include <climits>
#include <cmath>
#include <deque>
#include <map>
#include <vector>
#include <opencv2/imgproc.hpp>

#include "vision/surface/checkerboard_detail.hpp"

namespace keystone::vision::surface::detail {

namespace {

double sample(const cv::Mat& img, double x, double y) {
    x = std::clamp(x, 0.0, img.cols - 1.001);
    y = std::clamp(y, 0.0, img.rows - 1.001);
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    const double fx = x - x0, fy = y - y0;
    const uchar* r0 = img.ptr<uchar>(y0);
    const uchar* r1 = img.ptr<uchar>(y0 + 1);
    return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

// Whether the edge a-b has dark on one side and bright on the other: the
// two sides differ, and lie either side of the level half-way between dark
// and bright at the two corners (a diagonal across a square shaded by a
// fold differs from side to side too, but both its sides are bright, or
// both dark).
bool sidesDiffer(const cv::Mat& smooth, const Candidate& a, const Candidate& b) {
    const cv::Point2d d = b.p - a.p;
    const cv::Point2d n(-d.y * 0.22, d.x * 0.22);
    double diffs[3];
    for (int k = 0; k < 3; ++k) {
        const double t = 0.25 * (k + 1);
        const cv::Point2d m = a.p + d * t;
        const double left = sample(smooth, m.x + n.x, m.y + n.y), right = sample(smooth, m.x - n.x, m.y - n.y);
        const double mid = (1 - t) * a.mid + t * b.mid;
        if ((left - mid) * (right - mid) >= 0) return false;
        diffs[k] = left - right;
    }
    const double need = 0.3 * std::min(a.contrast, b.contrast);
    for (const double v : diffs)
        if (std::abs(v) < need || (v > 0) != (diffs[0] > 0)) return false;
    return true;
}

}  // namespace

std::vector<std::pair<int, int>> gridEdges(const cv::Mat& smooth, const std::vector<Candidate>& candidates,
                                           const CheckerboardOptions& options) {
    std::vector<std::pair<int, int>> out;
    if (candidates.size() < 4) return out;
    cv::Subdiv2D subdiv(cv::Rect(-2, -2, smooth.cols + 4, smooth.rows + 4));
    // The edges come back as coordinates: each candidate's index is found
    // by its (float) position, the first of those at one position (which
    // alone is inserted), in a sorted list.
    struct Key {
        float x, y;
        int index;
        bool operator<(const Key& o) const { return x != o.x ? x < o.x : y != o.y ? y < o.y : index < o.index; }
    };
    std::vector<Key> index;
    index.reserve(candidates.size());
    for (size_t i = 0; i < candidates.size(); ++i)
        index.push_back({static_cast<float>(candidates[i].p.x), static_cast<float>(candidates[i].p.y), static_cast<int>(i)});
    std::sort(index.begin(), index.end());
    for (size_t k = 0; k < index.size(); ++k)
        if (k == 0 || index[k].x != index[k - 1].x || index[k].y != index[k - 1].y) {
            const cv::Point2f p = candidates[static_cast<size_t>(index[k].index)].p;
            subdiv.insert(p);
        }
    const auto find = [&](float x, float y) {
        const auto it = std::lower_bound(index.begin(), index.end(), Key{x, y, INT_MIN});
        return it != index.end() && it->x == x && it->y == y ? it->index : -1;
    };
    
    std::vector<cv::Vec4f> list;
    subdiv.getEdgeList(list);
    std::vector<std::pair<int, int>> edges;
    for (const auto& e : list) {
        const int a = find(e[0], e[1]), b = find(e[2], e[3]);
        if (a < 0 || b < 0) continue;  // an edge to the triangulation's outer vertices
        edges.emplace_back(std::min(a, b), std::max(a, b));
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

    
    // Diagonals and edges across the background: alike on both sides.
    std::vector<std::pair<int, int>> sided;
    for (const auto& [a, b] : edges)
        if (sidesDiffer(smooth, candidates[static_cast<size_t>(a)], candidates[static_cast<size_t>(b)])) sided.emplace_back(a, b);

    
    // Edges spanning several quads: long against both ends' median. The
    // lengths at each candidate lie in one array, candidate by candidate.
    const auto length = [&](int a, int b) { return cv::norm(candidates[static_cast<size_t>(a)].p - candidates[static_cast<size_t>(b)].p); };
    std::vector<size_t> first(candidates.size() + 1, 0);
    for (const auto& [a, b] : sided) {
        ++first[static_cast<size_t>(a) + 1];
        ++first[static_cast<size_t>(b) + 1];
    }
    for (size_t i = 0; i < candidates.size(); ++i) first[i + 1] += first[i];
    std::vector<double> lengths(first.back());
    std::vector<size_t> fill(first.begin(), first.end() - 1);
    for (const auto& [a, b] : sided) {
        const double l = length(a, b);
        lengths[fill[static_cast<size_t>(a)]++] = l;
        lengths[fill[static_cast<size_t>(b)]++] = l;
    }
    std::vector<double> med(candidates.size(), 0.0);
    for (size_t i = 0; i < candidates.size(); ++i)
        if (first[i + 1] > first[i]) {
            const auto begin = lengths.begin() + static_cast<ptrdiff_t>(first[i]), end = lengths.begin() + static_cast<ptrdiff_t>(first[i + 1]);
            const auto at = begin + (end - begin) / 2;
            std::nth_element(begin, at, end);
            med[i] = *at;
        }
    for (const auto& [a, b] : sided) {
        const double l = length(a, b);
        const double m = std::min(med[static_cast<size_t>(a)], med[static_cast<size_t>(b)]);
        // Short edges are kept further: perspective foreshortens one
        // direction of the grid against the other.
        if (l <= options.maxEdgeRatio * m && l >= m / (1.6 * options.maxEdgeRatio)) out.emplace_back(a, b);
    }
    return out;
}

Labelling growGrid(const std::vector<Candidate>& candidates, const std::vector<std::pair<int, int>>& edges,
                   std::vector<bool>& taken) {
    const size_t n = candidates.size();
    Labelling result;
    result.label.assign(n, cv::Point(INT_MIN, INT_MIN));
    std::vector<std::vector<int>> adj(n);
    for (const auto& [a, b] : edges) {
        if (taken[static_cast<size_t>(a)] || taken[static_cast<size_t>(b)]) continue;
        adj[static_cast<size_t>(a)].push_back(b);
        adj[static_cast<size_t>(b)].push_back(a);
    }
    const auto P = [&](int i) { return candidates[static_cast<size_t>(i)].p; };
    const auto linked = [&](int a, int b) {
        const auto& l = adj[static_cast<size_t>(a)];
        return std::find(l.begin(), l.end(), b) != l.end();
    };

    // The most regular quad: a-b-c-d, sides alike, corners square; degree-4
    // corners (inside the board) first.
    double best = 1e9;
    int qa = -1, qb = -1, qc = -1, qd = -1;
    for (int a = 0; a < static_cast<int>(n); ++a) {
        const auto& na = adj[static_cast<size_t>(a)];
        for (size_t i = 0; i < na.size(); ++i)
            for (size_t j = 0; j < na.size(); ++j) {
                const int b = na[i], d = na[j];
                if (b == d) continue;
                const cv::Point2d ab = P(b) - P(a), ad = P(d) - P(a);
                if (ab.cross(ad) <= 0) continue;  // each quad once per corner: b then d counter-clockwise in the image
                const double cosA = ab.dot(ad) / (cv::norm(ab) * cv::norm(ad));
                if (std::abs(cosA) > 0.5) continue;
                for (const int c : adj[static_cast<size_t>(b)]) {
                    if (c == a || linked(a, c) || !linked(c, d)) continue;
                    const double s[4] = {cv::norm(ab), cv::norm(P(c) - P(b)), cv::norm(P(d) - P(c)), cv::norm(ad)};
                    const double ratio = *std::max_element(s, s + 4) / *std::min_element(s, s + 4);
                    const cv::Point2d cb = P(b) - P(c), cd = P(d) - P(c);
                    const double cosC = cb.dot(cd) / (cv::norm(cb) * cv::norm(cd));
                    int inner = 0;
                    for (const int v : {a, b, c, d}) inner += adj[static_cast<size_t>(v)].size() == 4;
                    const double score = (ratio - 1) + std::abs(cosA) + std::abs(cosC) + 0.5 * (4 - inner);
                    if (score < best) {
                        best = score;
                        qa = a;
                        qb = b;
                        qc = c;
                        qd = d;
                    }
                }
            }
    }
    if (qa < 0) return result;

    std::map<std::pair<int, int>, int> at;
    std::vector<cv::Point2d> ex(n), ey(n);
    std::deque<int> queue;
    const auto assign = [&](int v, cv::Point label, cv::Point2d x, cv::Point2d y) {
        const auto [it, fresh] = at.emplace(std::make_pair(label.x, label.y), v);
        if (!fresh) {
            if (it->second != v) result.conflict = true;
            return;
        }
        result.label[static_cast<size_t>(v)] = label;
        taken[static_cast<size_t>(v)] = true;
        ex[static_cast<size_t>(v)] = x;
        ey[static_cast<size_t>(v)] = y;
        ++result.count;
        queue.push_back(v);
    };
    const cv::Point2d x0 = 0.5 * ((P(qb) - P(qa)) + (P(qc) - P(qd))), y0 = 0.5 * ((P(qd) - P(qa)) + (P(qc) - P(qb)));
    assign(qa, {0, 0}, x0, y0);
    assign(qb, {1, 0}, x0, y0);
    assign(qc, {1, 1}, x0, y0);
    assign(qd, {0, 1}, x0, y0);

    while (!queue.empty()) {
        const int v = queue.front();
        queue.pop_front();
        const cv::Point lv = result.label[static_cast<size_t>(v)];
        // Local lattice directions from the labelled neighbours.
        cv::Point2d sx(0, 0), sy(0, 0);
        int cx = 0, cy = 0;
        for (const int w : adj[static_cast<size_t>(v)]) {
            const cv::Point lw = result.label[static_cast<size_t>(w)];
            if (lw.x == INT_MIN) continue;
            const cv::Point dl = lw - lv;
            if (std::abs(dl.x) + std::abs(dl.y) != 1) continue;
            if (dl.x != 0) {
                sx += (P(w) - P(v)) * dl.x;
                ++cx;
            } else {
                sy += (P(w) - P(v)) * dl.y;
                ++cy;
            }
        }
        if (cx) ex[static_cast<size_t>(v)] = sx / cx;
        if (cy) ey[static_cast<size_t>(v)] = sy / cy;
        const cv::Point2d e[4] = {ex[static_cast<size_t>(v)], -ex[static_cast<size_t>(v)], ey[static_cast<size_t>(v)], -ey[static_cast<size_t>(v)]};
        const cv::Point step[4] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
        for (const int w : adj[static_cast<size_t>(v)]) {
            if (result.label[static_cast<size_t>(w)].x != INT_MIN) continue;
            const cv::Point2d d = P(w) - P(v);
            int k = -1;
            double cosBest = 0.75;
            for (int q = 0; q < 4; ++q) {
                const double len = cv::norm(e[q]);
                if (len <= 0) continue;
                const double cosq = d.dot(e[q]) / (cv::norm(d) * len);
                const double ratio = cv::norm(d) / len;
                if (cosq > cosBest && ratio > 0.5 && ratio < 2.0) {
                    cosBest = cosq;
                    k = q;
                }
            }
            if (k < 0) continue;
            assign(w, lv + step[k], ex[static_cast<size_t>(v)], ey[static_cast<size_t>(v)]);
        }
    }
    return result;
}

}  // namespace keystone::vision::surface::detail
