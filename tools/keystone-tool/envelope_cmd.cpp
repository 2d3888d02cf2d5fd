// keystone-tool envelope: the operating-envelope sweep (sim/envelope.hpp).
// Renders every cell, tracks it with the planar tracker as keystoned
// --replay does, and writes envelope.md, envelope.csv, envelope.json and
// envelope.png (a table coloured by the gates) to the output directory.
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "sim/envelope.hpp"
#include "tools/keystone-tool/commands.hpp"

namespace keystone::tool {

namespace {

struct Column {
    const char* title;
    // Value text, and whether it meets its gate (nullopt: no gate).
    std::string (*text)(const sim::EnvelopeResult&);
    int (*verdict)(const sim::EnvelopeResult&);  // 1 meets, 0 fails, -1 no figure
};

// v with `decimals` digits after the point, then `suffix`; "-" when not finite.
std::string fmt(double v, int decimals, const char* suffix = "") {
    if (!std::isfinite(v)) return "-";
    std::ostringstream o;
    o.setf(std::ios::fixed);
    o.precision(decimals);
    o << v << suffix;
    return o.str();
}

int gate(double v, double limit, bool atMost) {
    if (!std::isfinite(v)) return -1;
    return atMost ? (v <= limit) : (v >= limit);
}

const Column kColumns[] = {
    {"lock", [](const sim::EnvelopeResult& r) { return fmt(100 * r.lockRate, 1, "%"); },
     [](const sim::EnvelopeResult& r) { return gate(r.lockRate, 0.98, false); }},
    {"corner px", [](const sim::EnvelopeResult& r) { return fmt(r.cornerMeanPx, 3); },
     [](const sim::EnvelopeResult& r) { return gate(r.cornerMeanPx, 0.3, true); }},
    {"angle med", [](const sim::EnvelopeResult& r) { return fmt(r.angleMedianDeg, 2); },
     [](const sim::EnvelopeResult& r) { return gate(r.angleMedianDeg, 0.5, true); }},
    {"angle p95", [](const sim::EnvelopeResult& r) { return fmt(r.angleP95Deg, 2); },
     [](const sim::EnvelopeResult& r) { return gate(r.angleP95Deg, 1.5, true); }},
    {"aspect med", [](const sim::EnvelopeResult& r) { return fmt(100 * r.aspectMedian, 2, "%"); },
     [](const sim::EnvelopeResult& r) { return gate(r.aspectMedian, 0.005, true); }},
    {"area min", [](const sim::EnvelopeResult& r) { return fmt(r.areaMin, 3); },
     [](const sim::EnvelopeResult& r) { return gate(r.areaMin, 0.9, false); }},
    {"wrong", [](const sim::EnvelopeResult& r) { return std::to_string(r.wrongLocks); },
     [](const sim::EnvelopeResult& r) { return r.tracked ? static_cast<int>(r.wrongLocks == 0) : -1; }},
    {"ms med", [](const sim::EnvelopeResult& r) { return fmt(r.msMedian, 2); },
     [](const sim::EnvelopeResult& r) { return gate(r.msMedian, 2.0, true); }},
};

std::string markdown(const std::vector<sim::EnvelopeResult>& results) {
    std::ostringstream o;
    o << "| group | cell | frame (cam px) | lock | corner error mean (px) | angle median / p95 (deg) | aspect median | "
         "min area | wrong locks | median ms | gates |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& r : results) {
        o << "| " << r.cell.group << (r.cell.promised ? "" : " (outside)") << " | " << r.cell.label << " | "
          << fmt(r.frameCameraPx, 1) << " | " << kColumns[0].text(r) << " | " << kColumns[1].text(r) << " | "
          << kColumns[2].text(r) << " / " << kColumns[3].text(r) << " | " << kColumns[4].text(r) << " | "
          << kColumns[5].text(r) << " | " << kColumns[6].text(r) << "/" << r.tracked << " | " << kColumns[7].text(r)
          << " | " << (r.meetsGates() ? "met" : "**not met**") << " |\n";
    }
    return o.str();
}

std::string csv(const std::vector<sim::EnvelopeResult>& results) {
    std::ostringstream o;
    o << "group,cell,scenario,effects,promised,green_frame_px,frame_camera_px,frames,judged,tracked,lock_rate,"
         "corner_error_mean_px,angle_median_deg,angle_p95_deg,aspect_median,area_min,wrong_locks,ms_median,"
         "always_inside,gates_met\n";
    for (const auto& r : results) {
        o << r.cell.group << ",\"" << r.cell.label << "\"," << r.cell.scenario << ",\"" << r.cell.effects << "\","
          << (r.cell.promised ? 1 : 0) << "," << r.greenFramePx << "," << r.frameCameraPx << "," << r.frames << ","
          << r.judged << "," << r.tracked << "," << r.lockRate << "," << r.cornerMeanPx << "," << r.angleMedianDeg
          << "," << r.angleP95Deg << "," << r.aspectMedian << "," << r.areaMin << "," << r.wrongLocks << ","
          << r.msMedian << "," << (r.alwaysInside ? 1 : 0) << "," << (r.meetsGates() ? 1 : 0) << "\n";
    }
    return o.str();
}

nlohmann::json json(const std::vector<sim::EnvelopeResult>& results) {
    nlohmann::json a = nlohmann::json::array();
    const auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    for (const auto& r : results)
        a.push_back({{"group", r.cell.group}, {"cell", r.cell.label}, {"scenario", r.cell.scenario},
                     {"effects", r.cell.effects}, {"promised", r.cell.promised}, {"green_frame_px", r.greenFramePx},
                     {"frame_camera_px", r.frameCameraPx}, {"frames", r.frames}, {"judged", r.judged},
                     {"tracked", r.tracked}, {"lock_rate", r.lockRate}, {"corner_error_mean_px", num(r.cornerMeanPx)},
                     {"angle_median_deg", num(r.angleMedianDeg)}, {"angle_p95_deg", num(r.angleP95Deg)},
                     {"aspect_median", num(r.aspectMedian)}, {"area_min", num(r.areaMin)},
                     {"wrong_locks", r.wrongLocks}, {"ms_median", num(r.msMedian)},
                     {"always_inside", r.alwaysInside}, {"gates_met", r.meetsGates()}});
    return a;
}

// The table as a picture: one row per cell, one column per figure, each
// figure's box green where it meets its gate, red where it does not, grey
// where there is no figure (never tracked); cells outside the promise are
// labelled so.
cv::Mat picture(const std::vector<sim::EnvelopeResult>& results) {
    const int labelW = 470, colW = 96, rowH = 22, headH = 34;
    const int ncol = static_cast<int>(std::size(kColumns));
    cv::Mat img(headH + rowH * static_cast<int>(results.size()) + 8, labelW + colW * ncol + 8, CV_8UC3,
                cv::Scalar(255, 255, 255));
    const auto font = cv::FONT_HERSHEY_SIMPLEX;
    for (int c = 0; c < ncol; ++c)
        cv::putText(img, kColumns[c].title, {labelW + c * colW + 6, 22}, font, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img, "cell (gates: lock>=98% corner<=0.3 angle<=0.5/1.5 aspect<=0.5% area>=0.9 wrong=0 ms<=2)", {6, 22},
                font, 0.36, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    for (size_t i = 0; i < results.size(); ++i) {
        const auto& r = results[i];
        const int y = headH + static_cast<int>(i) * rowH;
        const std::string label = r.cell.group + ": " + r.cell.label + (r.cell.promised ? "" : " [outside]");
        cv::putText(img, label.substr(0, 70), {6, y + 15}, font, 0.4, r.cell.promised ? cv::Scalar(0, 0, 0) : cv::Scalar(120, 60, 0), 1,
                    cv::LINE_AA);
        for (int c = 0; c < ncol; ++c) {
            const int v = kColumns[c].verdict(r);
            const cv::Scalar fill = v < 0 ? cv::Scalar(200, 200, 200) : v ? cv::Scalar(140, 220, 140) : cv::Scalar(130, 130, 240);
            const cv::Rect box(labelW + c * colW, y, colW - 2, rowH - 2);
            cv::rectangle(img, box, fill, cv::FILLED);
            cv::putText(img, kColumns[c].text(r), {box.x + 6, y + 15}, font, 0.42, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
        }
    }
    return img;
}

// One JSON object per frame of every cell: what the tracker did and how far
// it was from the truth.
std::string traceLines(const std::vector<sim::EnvelopeResult>& results) {
    std::ostringstream o;
    for (const auto& r : results)
        for (const auto& f : r.trace)
            o << nlohmann::json{{"cell", r.cell.label},     {"frame", f.frame},
                                {"state", f.tracking ? "tracking" : "searching"},
                                {"corner_error_px", f.cornerErrorPx}, {"angle_error_deg", f.angleErrorDeg},
                                {"sides", f.sidesSeen},      {"residual_px", f.residualPx},
                                {"filter_score", f.filterScore}, {"ms", f.ms}}
                     .dump()
              << "\n";
    return o.str();
}

void writeText(const std::filesystem::path& path, const std::string& text) {
    const std::filesystem::path tmp = path.string() + ".tmp";
    {
        std::ofstream out(tmp, std::ios::out | std::ios::trunc);
        out << text;
        out.flush();
        if (!out) throw std::runtime_error("Failed to write " + tmp.string());
    }
    std::filesystem::rename(tmp, path);
}

}  // namespace

int runEnvelope(int argc, char** argv) {
    std::string out = "envelope-out";
    bool quick = false;
    std::string only, effects, scenario = "hold", trace;
    int frames = 0, jobs = 1;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
            return argv[++i];
        };
        if (arg == "--out") out = value();
        else if (arg == "--quick") quick = true;
        else if (arg == "--frames") frames = std::stoi(value());
        else if (arg == "--jobs") jobs = std::stoi(value());
        else if (arg == "--only") only = value();
        else if (arg == "--effects") effects = value();
        else if (arg == "--scenario") scenario = value();
        else if (arg == "--trace") trace = value();
        else if (arg == "--help" || arg == "-h") {
            std::printf("usage: keystone-tool envelope [--out DIR] [--quick] [--frames N] [--jobs N] [--only TEXT]\n"
                        "                             [--effects SPEC [--scenario NAME]] [--trace FILE]\n");
            return 0;
        } else throw std::invalid_argument("unknown argument '" + arg + "'");
    }
    if (frames == 0) frames = quick ? 24 : 45;
    if (frames < 10 || frames > 10000) throw std::invalid_argument("--frames: must be 10..10000");
    if (jobs < 1 || jobs > 64) throw std::invalid_argument("--jobs: must be 1..64");

    std::vector<sim::EnvelopeCell> cells = sim::envelopeCells(quick);
    // --effects: one cell of the caller's, instead of the sweep's.
    if (!effects.empty()) cells = {{"custom", effects, scenario, effects, true}};
    // --only: the cells whose label or effects contain TEXT.
    if (!only.empty()) {
        std::erase_if(cells, [&](const sim::EnvelopeCell& c) {
            return c.label.find(only) == std::string::npos && c.effects.find(only) == std::string::npos;
        });
        if (cells.empty()) throw std::invalid_argument("--only: no cell's label or effects contain '" + only + "'");
    }
    std::vector<sim::EnvelopeResult> results(cells.size());
    std::atomic<size_t> next{0};
    std::mutex print;
    const auto start = std::chrono::steady_clock::now();
    const auto worker = [&] {
        for (size_t k; (k = next++) < cells.size();) {
            results[k] = sim::runEnvelopeCell(cells[k], frames, 7);
            const std::lock_guard<std::mutex> lock(print);
            const auto& r = results[k];
            std::fprintf(stderr, "envelope: %-12s %-55s lock %5.1f%%  corner %s px  angle %s/%s  %s\n", r.cell.group.c_str(),
                         r.cell.label.c_str(), 100 * r.lockRate, fmt(r.cornerMeanPx, 3).c_str(),
                         fmt(r.angleMedianDeg, 2).c_str(), fmt(r.angleP95Deg, 2).c_str(),
                         r.meetsGates() ? "met" : "NOT MET");
        }
    };
    std::vector<std::thread> pool;
    for (int j = 1; j < jobs; ++j) pool.emplace_back(worker);
    worker();
    for (auto& t : pool) t.join();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    std::filesystem::create_directories(out);
    const std::filesystem::path dir(out);
    writeText(dir / "envelope.md", markdown(results));
    writeText(dir / "envelope.csv", csv(results));
    writeText(dir / "envelope.json", json(results).dump(1) + "\n");
    if (!trace.empty()) writeText(trace, traceLines(results));
    if (!cv::imwrite((dir / "envelope.png").string(), picture(results)))
        throw std::runtime_error("Failed to write " + (dir / "envelope.png").string());
    int met = 0, promised = 0, metPromised = 0;
    for (const auto& r : results) {
        met += r.meetsGates();
        promised += r.cell.promised;
        metPromised += r.cell.promised && r.meetsGates();
    }
    std::printf("envelope: %zu cells x %d frames in %.1f s; gates met in %d of %d promised cells (%d of %zu in all); "
                "wrote %s/envelope.{md,csv,json,png}\n",
                cells.size(), frames, seconds, metPromised, promised, met, cells.size(), out.c_str());
    return 0;
}

}  // namespace keystone::tool
