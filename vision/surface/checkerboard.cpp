// The checkerboard pattern and the detector's orchestration: candidates,
// grid, labels, orientation, completion of missed corners, refinement.
#include "vision/surface/checkerboard.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

#include "vision/surface/checkerboard_detail.hpp"

namespace keystone::vision::surface {

CheckerboardPattern makeCheckerboardPattern(cv::Size projector, cv::Size inner, double margin) {
    if (projector.width <= 0 || projector.height <= 0) throw std::invalid_argument("checkerboard pattern: projector size must be positive");
    if (inner.width < 2 || inner.height < 2) throw std::invalid_argument("checkerboard pattern: at least 2x2 inner corners");
    if (!(margin >= 0 && margin < 0.5)) throw std::invalid_argument("checkerboard pattern: margin must be in [0, 0.5)");
    const int cols = inner.width + 1, rows = inner.height + 1;
    const double usableW = projector.width * (1 - 2 * margin), usableH = projector.height * (1 - 2 * margin);
    const int side = static_cast<int>(std::floor(std::min(usableW / cols, usableH / rows)));
    if (side < 2) throw std::invalid_argument("checkerboard pattern: squares smaller than 2 px");
    const int left = (projector.width - side * cols) / 2, top = (projector.height - side * rows) / 2;

    CheckerboardPattern p;
    p.inner = inner;
    p.squarePx = side;
    // Pixel x covers [x - 0.5, x + 0.5]: the board spans [left - 0.5, left + cols * side - 0.5].
    p.board = cv::Rect2d(left - 0.5, top - 0.5, side * cols, side * rows);
    p.image = cv::Mat(projector, CV_8UC3, cv::Scalar::all(255));
    for (int j = 0; j < rows; ++j)
        for (int i = 0; i < cols; ++i)
            if ((i + j) % 2 == 0)
                p.image(cv::Rect(left + i * side, top + j * side, side, side)).setTo(cv::Scalar::all(0));
    for (int j = 1; j <= inner.height; ++j)
        for (int i = 1; i <= inner.width; ++i) p.corners.emplace_back(left + i * side - 0.5, top + j * side - 0.5);
    return p;
}

namespace {

using detail::Candidate;

// The labelled corners, dense over the box of the labels they started
// with: [i0, i0 + w) x [j0, j0 + h), column-major (the order of the
// labels (i, j) sorted). A few thousand lookups per detection, so no map.
struct Grid {
    int i0 = 0, j0 = 0, w = 0, h = 0;
    std::vector<cv::Point2d> cell;
    std::vector<uint8_t> present;
    int count = 0;
    int iMin = INT_MAX, iMax = INT_MIN, jMin = INT_MAX, jMax = INT_MIN;  // extent of the present points

    void reset(int iLo, int iHi, int jLo, int jHi) {
        i0 = iLo;
        j0 = jLo;
        w = iHi - iLo + 1;
        h = jHi - jLo + 1;
        cell.assign(static_cast<size_t>(w) * static_cast<size_t>(h), cv::Point2d());
        present.assign(cell.size(), 0);
        count = 0;
    }
    bool inside(int i, int j) const { return i >= i0 && j >= j0 && i < i0 + w && j < j0 + h; }
    size_t index(int i, int j) const { return static_cast<size_t>(i - i0) * static_cast<size_t>(h) + static_cast<size_t>(j - j0); }
    bool has(int i, int j) const { return inside(i, j) && present[index(i, j)]; }
    cv::Point2d get(int i, int j) const { return cell[index(i, j)]; }
    // (i, j) must lie inside the box.
    void set(int i, int j, cv::Point2d p) {
        const size_t k = index(i, j);
        count += !present[k];
        present[k] = 1;
        cell[k] = p;
    }
    void erase(int i, int j) {
        if (!has(i, j)) return;
        present[index(i, j)] = 0;
        --count;
    }
    int size() const { return count; }
    // f(i, j, position) for each present point, in label order.
    template <typename F>
    void each(F&& f) const { eachOf(*this, f); }
    template <typename F>
    void each(F&& f) { eachOf(*this, f); }
    template <typename Self, typename F>
    static void eachOf(Self& g, F& f) {
        for (int i = g.i0; i < g.i0 + g.w; ++i)
            for (int j = g.j0; j < g.j0 + g.h; ++j)
                if (const size_t k = g.index(i, j); g.present[k]) f(i, j, g.cell[k]);
    }
    int width() const { return iMax - iMin + 1; }
    int height() const { return jMax - jMin + 1; }
};

void updateExtent(Grid& g) {
    g.iMin = g.jMin = INT_MAX;
    g.iMax = g.jMax = INT_MIN;
    g.each([&](int i, int j, const cv::Point2d&) {
        g.iMin = std::min(g.iMin, i);
        g.iMax = std::max(g.iMax, i);
        g.jMin = std::min(g.jMin, j);
        g.jMax = std::max(g.jMax, j);
    });
}

// Outer rows and columns holding less than a third of their length are
// stray candidates that joined the grid (a corner-like spot just outside
// the board), not the board's own border: they are cut.
void trimStrays(Grid& g) {
    for (bool cut = true; cut && g.size() > 4;) {
        cut = false;
        updateExtent(g);
        const auto count = [&](bool column, int k) {
            int n = 0;
            g.each([&](int i, int j, const cv::Point2d&) { n += (column ? i : j) == k; });
            return n;
        };
        const struct { bool column; int k; int length; } sides[4] = {
            {true, g.iMin, g.height()}, {true, g.iMax, g.height()}, {false, g.jMin, g.width()}, {false, g.jMax, g.width()}};
        for (const auto& s : sides) {
            if (3 * count(s.column, s.k) >= s.length) continue;
            for (int i = g.iMin; i <= g.iMax; ++i)
                for (int j = g.jMin; j <= g.jMax; ++j)
                    if ((s.column ? i : j) == s.k) g.erase(i, j);
            cut = true;
            break;
        }
    }
    updateExtent(g);
}

Grid toGrid(const std::vector<Candidate>& c, const detail::Labelling& l) {
    Grid g;
    int iLo = INT_MAX, iHi = INT_MIN, jLo = INT_MAX, jHi = INT_MIN;
    for (const cv::Point q : l.label)
        if (q.x != INT_MIN) {
            iLo = std::min(iLo, q.x);
            iHi = std::max(iHi, q.x);
            jLo = std::min(jLo, q.y);
            jHi = std::max(jHi, q.y);
        }
    if (iLo > iHi) return g;
    g.reset(iLo, iHi, jLo, jHi);
    for (size_t k = 0; k < c.size(); ++k) {
        const cv::Point q = l.label[k];
        if (q.x != INT_MIN) g.set(q.x, q.y, c[k].p);
    }
    // A corner of the board is the corner of at least one complete quad; a
    // stray candidate hanging on by an edge or two is not.
    Grid quads = g;
    g.each([&](int i, int j, const cv::Point2d&) {
        bool inQuad = false;
        for (const int di : {-1, 1})
            for (const int dj : {-1, 1}) inQuad = inQuad || (g.has(i + di, j) && g.has(i, j + dj) && g.has(i + di, j + dj));
        if (!inQuad) quads.erase(i, j);
    });
    trimStrays(quads);
    return quads;
}

// Predicted position of a missing lattice point from its labelled neighbours.
bool predict(const Grid& g, int i, int j, cv::Point2d& out) {
    cv::Point2d sum(0, 0);
    int n = 0;
    const int dirs[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
    for (const auto& d : dirs) {
        if (g.has(i + d[0], j + d[1]) && g.has(i + 2 * d[0], j + 2 * d[1])) {
            sum += 2 * g.get(i + d[0], j + d[1]) - g.get(i + 2 * d[0], j + 2 * d[1]);
            ++n;
        }
    }
    for (const int di : {-1, 1})
        for (const int dj : {-1, 1})
            if (g.has(i + di, j) && g.has(i, j + dj) && g.has(i + di, j + dj)) {
                sum += g.get(i + di, j) + g.get(i, j + dj) - g.get(i + di, j + dj);
                ++n;
            }
    if (n == 0) return false;
    out = sum / n;
    return true;
}

// Spacing to the nearest lattice neighbour.
double spacing(const Grid& g, int i, int j) {
    const cv::Point2d p = g.get(i, j);
    double s = 1e9;
    const int dirs[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
    for (const auto& d : dirs)
        if (g.has(i + d[0], j + d[1])) s = std::min(s, cv::norm(g.get(i + d[0], j + d[1]) - p));
    return s;
}

// Each inner point of the grid lies near the middle of its neighbours: a
// wrong label or a stray candidate breaks that.
bool consistent(const Grid& g) {
    bool regular = true;
    g.each([&](int i, int j, const cv::Point2d& p) {
        for (const auto& d : {std::make_pair(1, 0), std::make_pair(0, 1)}) {
            if (!regular || !g.has(i - d.first, j - d.second) || !g.has(i + d.first, j + d.second)) continue;
            const cv::Point2d a = g.get(i - d.first, j - d.second), b = g.get(i + d.first, j + d.second);
            const cv::Point2d mid = 0.5 * (a + b);
            const double la = cv::norm(p - a), lb = cv::norm(b - p);
            if (cv::norm(p - mid) > 0.25 * cv::norm(b - a) || la > 1.8 * lb || lb > 1.8 * la) regular = false;
        }
    });
    return regular;
}

// The images and seeds of one detection, computed once for every screen.
struct Prepared {
    cv::Mat gray;  // CV_8U, the input's pixels
    const cv::Mat* smooth = nullptr;
    const cv::Mat* half = nullptr;
    std::vector<detail::Seed> seeds;
    int border = 0;
};

// Checks the input and runs the first pass; empty reason when ready.
std::string prepare(const cv::Mat& image, cv::Size inner, const CheckerboardOptions& options, detail::Workspace& ws,
                    Prepared& out) {
    if (image.empty()) return "empty image";
    if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return "image must be 8-bit grey or BGR";
    if (inner.width < 2 || inner.height < 2) return "the board needs at least 2x2 inner corners";
    if (image.channels() == 3) {
        cv::cvtColor(image, ws.gray, cv::COLOR_BGR2GRAY);
        out.gray = ws.gray;
    } else {
        out.gray = image;
    }
    out.border = std::clamp(options.maxRadius, 1, 15) + 2;
    if (out.gray.cols < 4 * out.border || out.gray.rows < 4 * out.border) return "image too small";
    cv::GaussianBlur(out.gray, ws.smooth, cv::Size(3, 3), 0.8);
    cv::pyrDown(ws.smooth, ws.half);
    out.smooth = &ws.smooth;
    out.half = &ws.half;
    return {};
}

CheckerboardDetection detectOnce(const Prepared& prep, cv::Size inner, const CheckerboardOptions& options,
                                 detail::Screen screen, detail::Workspace& ws) {
    CheckerboardDetection out;
    const int total = inner.width * inner.height;
    const cv::Mat& gray = prep.gray;
    const cv::Mat& smooth = *prep.smooth;
    const int border = prep.border;
    std::vector<Candidate> candidates = detail::findCandidates(smooth, *prep.half, prep.seeds, options, screen);
    for (const auto& c : candidates) out.candidates.push_back(c.p);
    if (static_cast<int>(candidates.size()) < total * 3 / 4) {
        out.reason = "found " + std::to_string(candidates.size()) + " corner candidates, too few for the " +
                     std::to_string(total) + " asked";
        return out;
    }
    const auto edges = detail::gridEdges(smooth, candidates, options);
    out.edges = edges;

    // Every grid component; the board is the one of the asked size.
    std::vector<bool> taken(candidates.size(), false);
    std::vector<Grid> grids;
    for (int k = 0; k < 16; ++k) {
        const detail::Labelling l = detail::growGrid(candidates, edges, taken);
        if (l.count < 4) break;
        grids.push_back(toGrid(candidates, l));
    }
    const auto fits = [&](const Grid& g) {
        return (g.width() == inner.width && g.height() == inner.height) ||
               (g.width() == inner.height && g.height() == inner.width);
    };
    int board = -1, others = 0;
    for (size_t k = 0; k < grids.size(); ++k) {
        const Grid& g = grids[k];
        if (fits(g) && g.size() >= total * 3 / 4) {
            if (board >= 0) {
                out.reason = "two boards of the asked size in view";
                return out;
            }
            board = static_cast<int>(k);
        } else if (g.size() >= std::max(6, total / 4)) {
            ++others;
        }
    }
    if (board < 0) {
        int largest = -1;
        for (size_t k = 0; k < grids.size(); ++k)
            if (largest < 0 || grids[k].size() > grids[static_cast<size_t>(largest)].size()) largest = static_cast<int>(k);
        out.reason = largest < 0 ? "no grid of corners found"
                                 : "the largest grid found is " + std::to_string(grids[static_cast<size_t>(largest)].width()) + "x" +
                                       std::to_string(grids[static_cast<size_t>(largest)].height()) + ", not " +
                                       std::to_string(inner.width) + "x" + std::to_string(inner.height);
        return out;
    }
    if (others > 0) {
        out.reason = "another grid of corners in view besides the board";
        return out;
    }
    Grid g = grids[static_cast<size_t>(board)];
    if (!consistent(g)) {
        out.reason = "the grid of corners is not regular";
        return out;
    }

    // Refinement, then the corners the candidates missed: predicted from
    // their labelled neighbours, refined, and confirmed by the ring test.
    std::vector<double> sp;
    g.each([&](int i, int j, const cv::Point2d&) { sp.push_back(spacing(g, i, j)); });
    std::nth_element(sp.begin(), sp.begin() + static_cast<ptrdiff_t>(sp.size() / 2), sp.end());
    const double medianSpacing = sp[sp.size() / 2];
    // The envelope over the grid and a square and a window beyond it (the
    // missed corners at its border, the refinement's patches).
    double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
    g.each([&](int, int, const cv::Point2d& p) {
        x0 = std::min(x0, p.x);
        y0 = std::min(y0, p.y);
        x1 = std::max(x1, p.x);
        y1 = std::max(y1, p.y);
    });
    const double reach = 1.5 * medianSpacing + 20;
    const cv::Rect2d region(x0 - reach, y0 - reach, x1 - x0 + 2 * reach, y1 - y0 + 2 * reach);
    const detail::Envelope envelope = detail::shadingEnvelope(ws.half, ws.quarter, medianSpacing, region, ws);
    // The window: 0.3 x the distance to the nearest grid neighbour, at most
    // 12 px. On a board of small squares (median spacing under 20 px: a
    // dense board projected on a curtain) a defocused corner's blur reaches
    // further, and the window is half the spacing up to 9 px; a board of
    // large squares (photographs of printed boards) keeps the narrow window,
    // which sharp corners need.
    const bool smallSquares = medianSpacing < 20.0;
    const auto window = [&](double s) {
        if (options.refineHalfWindow > 0) return std::min(options.refineHalfWindow, 31);
        const double w = smallSquares ? std::max(0.3 * s, std::min(0.5 * s, 9.0)) : 0.3 * s;
        return std::clamp(static_cast<int>(std::lround(w)), 2, 12);
    };
    const auto refine = [&](double s, cv::Point2d& q) {
        return detail::refineCorner(smooth, envelope, window(s), q, ws.patch);
    };
    Grid refined = g;
    refined.each([&](int i, int j, cv::Point2d& p) {
        cv::Point2d q = p;
        if (refine(spacing(g, i, j), q)) p = q;
    });
    g = refined;
    for (int pass = 0; pass < 3 && g.size() < total; ++pass) {
        for (int j = g.jMin; j <= g.jMax; ++j)
            for (int i = g.iMin; i <= g.iMax; ++i) {
                if (g.has(i, j)) continue;
                cv::Point2d q;
                if (!predict(g, i, j, q)) continue;
                const int xi = static_cast<int>(std::lround(q.x)), yi = static_cast<int>(std::lround(q.y));
                if (xi < border || yi < border || xi >= gray.cols - border || yi >= gray.rows - border) continue;
                g.set(i, j, q);
                const double s = spacing(g, i, j);
                if (!refine(s, q) || cv::norm(q - g.get(i, j)) > 0.5 * window(s)) {
                    g.erase(i, j);
                    continue;
                }
                bool ring = false;
                for (int dy = -1; dy <= 1 && !ring; ++dy)
                    for (int dx = -1; dx <= 1 && !ring; ++dx)
                        ring = detail::ringTest(smooth, static_cast<int>(std::lround(q.x)) + dx,
                                                static_cast<int>(std::lround(q.y)) + dy, options) > 0;
                if (ring)
                    g.set(i, j, q);
                else
                    g.erase(i, j);
            }
    }
    if (g.size() != total) {
        out.reason = "found " + std::to_string(g.size()) + " of the " + std::to_string(total) + " corners";
        return out;
    }
    if (!consistent(g)) {
        out.reason = "the grid of corners is not regular";
        return out;
    }

    // Orientation: of the lattice's eight symmetries, those that give
    // inner.width columns, keep the image's handedness and put the first
    // corner at the top-left (columns running right, rows down).
    cv::Point2d Ex(0, 0), Ey(0, 0);
    g.each([&](int i, int j, const cv::Point2d& p) {
        if (g.has(i + 1, j)) Ex += g.get(i + 1, j) - p;
        if (g.has(i, j + 1)) Ey += g.get(i, j + 1) - p;
    });
    Ex *= 1.0 / cv::norm(Ex);
    Ey *= 1.0 / cv::norm(Ey);
    double bestScore = -1e9;
    bool bestSwap = false;
    int bestSx = 1, bestSy = 1;
    for (const bool swap : {false, true}) {
        if ((swap ? g.height() : g.width()) != inner.width) continue;
        for (const int sx : {1, -1})
            for (const int sy : {1, -1}) {
                const cv::Point2d colDir = sx * (swap ? Ey : Ex), rowDir = sy * (swap ? Ex : Ey);
                if (colDir.cross(rowDir) <= 0) continue;
                const double score = colDir.x + rowDir.y;
                if (score > bestScore) {
                    bestScore = score;
                    bestSwap = swap;
                    bestSx = sx;
                    bestSy = sy;
                }
            }
    }
    if (bestScore < -1e8) {
        out.reason = "no orientation of the grid fits";
        return out;
    }
    out.corners.resize(static_cast<size_t>(total));
    g.each([&](int i, int j, const cv::Point2d& p) {
        const int a = bestSwap ? j : i, b = bestSwap ? i : j;
        const int aMin = bestSwap ? g.jMin : g.iMin, aMax = bestSwap ? g.jMax : g.iMax;
        const int bMin = bestSwap ? g.iMin : g.jMin, bMax = bestSwap ? g.iMax : g.jMax;
        const int col = bestSx > 0 ? a - aMin : aMax - a;
        const int row = bestSy > 0 ? b - bMin : bMax - b;
        out.corners[static_cast<size_t>(row * inner.width + col)] = p;
    });
    out.found = true;
    return out;
}

}  // namespace

CheckerboardDetection detectCheckerboard(const cv::Mat& image, cv::Size inner, const CheckerboardOptions& options) {
    detail::Workspace& ws = detail::threadWorkspace();
    Prepared prep;
    if (std::string reason = prepare(image, inner, options, ws, prep); !reason.empty()) {
        CheckerboardDetection d;
        d.reason = std::move(reason);
        return d;
    }
    // First the seeds at quarter resolution, where a board of large
    // squares (a photograph of a printed board) stands out from the
    // background's texture and the first pass costs a quarter: few seeds,
    // screened at half resolution. When that finds no board (squares too
    // small for a quarter of the resolution), the seeds at half
    // resolution: the strict screen, which can drop the odd weak corner of
    // a board in low contrast, then the lenient screen, then the ring test
    // on every seed (the extra cost falls on the images without a board).
    const int total = inner.width * inner.height;
    cv::pyrDown(ws.half, ws.quarter);
    prep.seeds = detail::findSeeds(ws.quarter, ws, options, total, 2);
    CheckerboardDetection d = detectOnce(prep, inner, options, detail::Screen::Coarse, ws);
    if (d.found) return d;
    prep.seeds = detail::findSeeds(ws.half, ws, options, total, 6);
    for (const detail::Screen screen : {detail::Screen::Strict, detail::Screen::Lenient, detail::Screen::None}) {
        d = detectOnce(prep, inner, options, screen, ws);
        if (d.found || d.candidates.empty()) break;
    }
    return d;
}

}  // namespace keystone::vision::surface
