// The subcommands of keystone-tool; each takes argv from its own name on and
// returns the exit status. Errors are thrown as std::exception with a message.
#pragma once

namespace keystone::tool {

int runSim(int argc, char** argv);
int runDemo(int argc, char** argv);
int runEvaluate(int argc, char** argv);
int runWarp(int argc, char** argv);
int runEnvelope(int argc, char** argv);
int runFitSurface(int argc, char** argv);
int runDetectCheckerboard(int argc, char** argv);
int runCalibrateCamera(int argc, char** argv);
int runSurfaceSheet(int argc, char** argv);
int runCalibrateProcam(int argc, char** argv);
int runCompareProcam(int argc, char** argv);

}  // namespace keystone::tool
