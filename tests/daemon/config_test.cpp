// The configuration file: defaults, the shipped files, and errors that
// name the file, the line and the key.
#include <gtest/gtest.h>

#include "daemon/config.hpp"

namespace keystone::daemon {
namespace {

std::string errorOf(const std::string& text) {
    try {
        parseConfig(text, "test.conf");
    } catch (const ConfigError& e) {
        return e.what();
    }
    return "(no error)";
}

TEST(Config, EmptyIsDefaults) {
    const Config c = parseConfig("", "empty.conf");
    EXPECT_EQ(c.camera, CameraKind::Sim);
    EXPECT_EQ(c.display, DisplayKind::Headless);
    EXPECT_EQ(c.maxClients, 16);
    EXPECT_EQ(c.content.kind, ContentKind::Pattern);
}

TEST(Config, ShippedFilesAreValid) {
    const Config sim = loadConfig(KEYSTONE_SOURCE_DIR "/config/sim.conf");
    EXPECT_EQ(sim.camera, CameraKind::Sim);
    EXPECT_EQ(sim.display, DisplayKind::SimProjector);
    const Config board = loadConfig(KEYSTONE_SOURCE_DIR "/config/keystoned.conf");
    EXPECT_EQ(board.camera, CameraKind::V4L2);
    EXPECT_EQ(board.device, "/dev/video0");
    EXPECT_EQ(board.display, DisplayKind::Kms);
}

TEST(Config, Values) {
    const Config c = parseConfig(
        "[camera]\nsource = \"v4l2\"\ndevice = \"/dev/video2\"\nwidth = 320\nframe_rate = 25.5\n"
        "[content]\nimage = \"/srv/a.png\"\n[daemon]\nmax_clients = 3\nsocket = \"/tmp/k.sock\"\n",
        "v.conf");
    EXPECT_EQ(c.device, "/dev/video2");
    EXPECT_EQ(c.cameraWidth, 320);
    EXPECT_DOUBLE_EQ(c.frameRate, 25.5);
    EXPECT_EQ(c.content, (ContentSpec{ContentKind::Image, "/srv/a.png"}));
    EXPECT_EQ(c.maxClients, 3);
    EXPECT_EQ(socketPath(c), "/tmp/k.sock");
    EXPECT_FALSE(c.simLockstep);
    EXPECT_TRUE(parseConfig("[sim]\npace = \"lockstep\"\n", "p.conf").simLockstep);
    EXPECT_FALSE(parseConfig("[sim]\npace = \"realtime\"\n", "p.conf").simLockstep);
}

TEST(Config, ErrorsNameFileLineAndKey) {
    EXPECT_EQ(errorOf("[camera]\nsource = \"usb\"\n"), "test.conf:2: camera.source: must be one of sim, v4l2, replay, libcamera");
    EXPECT_EQ(errorOf("\n\n[daemon]\nmax_clients = \"many\"\n"), "test.conf:4: daemon.max_clients: must be an integer");
    EXPECT_EQ(errorOf("[daemon]\nmax_clients = 0\n"), "test.conf:2: daemon.max_clients: must be between 1 and 1024");
    EXPECT_EQ(errorOf("[camera]\nwidht = 5\n"), "test.conf:2: camera.widht: unknown key");
    EXPECT_EQ(errorOf("[cmaera]\n"), "test.conf:1: cmaera: unknown table or key");
    EXPECT_EQ(errorOf("[content]\npattern = \"zebra\"\n").rfind("test.conf:2: content.pattern: unknown pattern", 0), 0u);
    // Which of the two keys is named depends on the table's key order; the
    // line is that key's.
    const std::string both = errorOf("[content]\npattern = \"grid\"\nimage = \"a.png\"\n");
    EXPECT_TRUE(both.rfind("test.conf:3: content.image: give only one of", 0) == 0 ||
                both.rfind("test.conf:2: content.pattern: give only one of", 0) == 0)
        << both;
    EXPECT_EQ(errorOf("[camera]\nsource = \"replay\"\n"),
              "test.conf:2: camera.replay_dir: required when camera.source is \"replay\"");
    EXPECT_EQ(errorOf("[camera]\nframe_rate = 0\n"), "test.conf:2: camera.frame_rate: must be between 1 and 240");
    EXPECT_EQ(errorOf("[sim]\n\npace = \"fast\"\n"), "test.conf:3: sim.pace: must be one of realtime, lockstep");
    EXPECT_EQ(errorOf("[sim]\npace = 2\n"), "test.conf:2: sim.pace: must be one of realtime, lockstep");
}

TEST(Config, SyntaxErrorHasLine) {
    const std::string e = errorOf("[daemon]\nmax_clients = 4\nwatchdog = yes\n");
    EXPECT_EQ(e.rfind("test.conf:3: ", 0), 0u) << e;
}

TEST(Config, MissingFile) {
    try {
        loadConfig("/nonexistent/keystoned.conf");
        FAIL() << "no error";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("/nonexistent/keystoned.conf"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos);
    }
}

TEST(Config, StatePaths) {
    Config c;
    c.stateDirectory = "/var/lib/k";
    EXPECT_EQ(statePath(c, "calibration.yml"), "/var/lib/k/calibration.yml");
    EXPECT_EQ(statePath(c, "/etc/cal.yml"), "/etc/cal.yml");
}

}  // namespace
}  // namespace keystone::daemon

namespace keystone::daemon {
namespace {

TEST(Config, ControlSocketLimits) {
    const Config c = parseConfig("[daemon]\nmax_clients_per_uid = 3\nidle_timeout = 2.5\nworker_queue = 4\n", "t.conf");
    EXPECT_EQ(c.maxClientsPerUid, 3);
    EXPECT_DOUBLE_EQ(c.idleTimeoutSec, 2.5);
    EXPECT_EQ(c.workerQueue, 4);
    for (const char* bad : {"[daemon]\nidle_timeout = -1\n", "[daemon]\nidle_timeout = nan\n",
                            "[daemon]\nworker_queue = 0\n", "[daemon]\nmax_clients_per_uid = 5000\n"}) {
        try {
            parseConfig(bad, "t.conf");
            ADD_FAILURE() << "accepted: " << bad;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find("t.conf:2: daemon."), std::string::npos) << e.what();
        }
    }
}

}  // namespace
}  // namespace keystone::daemon
