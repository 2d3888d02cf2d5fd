#include "drivers/calibration_store.hpp"

#include "drivers/files.hpp"

namespace keystone::drivers {

vision::ProCamPair loadCalibrationFile(const std::string& path) {
    return vision::parseCalibration(readFile(path), path);
}

void saveCalibrationFile(const std::string& path, const vision::ProCamPair& pair) {
    writeFileAtomic(path, vision::serializeCalibration(pair));
}

}  // namespace keystone::drivers
