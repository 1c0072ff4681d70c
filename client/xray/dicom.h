// X-ray images as DICOM files (GDCM): X-Ray Radiofluoroscopic Image Storage
// (modality RF, as a C-arm's images are), 16-bit MONOCHROME2, with the
// geometry a viewer reads: Imager Pixel Spacing (the pixel pitch at the
// detector), Distance Source to Detector and to Patient (the isocentre), the
// positioner's primary and secondary angles (LAO/RAO, CRAN/CAUD).
//
// Thread: any. Not real-time.
#pragma once

#include <opencv2/core.hpp>
#include <cstdint>
#include <filesystem>
#include <string>

#include "client/xray/carm.h"

namespace kwsim::xray {

struct XrayDicomInfo {
  CArmGeometry geometry;
  std::string patient_name = "KWSIM^PHANTOM";  // the trainee's id goes into PatientID
  std::string patient_id = "kwsim";
  std::string series_description = "kwsim X-ray";
  uint32_t shot_number = 1;       // InstanceNumber
  double exposure_s = 0.0;        // ExposureTime (in ms in the file)
};

// `image`: CV_8UC1 or CV_16UC1, rows × columns of the geometry. Throws
// std::invalid_argument for another type or size, std::runtime_error naming
// the path when GDCM cannot write it.
void WriteXrayDicom(const std::filesystem::path& path, const cv::Mat& image, const XrayDicomInfo& info);

}  // namespace kwsim::xray
