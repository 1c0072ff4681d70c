#include "client/xray/dicom.h"

#include <gdcmAttribute.h>
#include <gdcmImage.h>
#include <gdcmImageWriter.h>
#include <gdcmMediaStorage.h>
#include <gdcmUIDGenerator.h>

#include <cstdio>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <vector>

namespace kwsim::xray {

void WriteXrayDicom(const std::filesystem::path& path, const cv::Mat& image, const XrayDicomInfo& info) {
  const CArmGeometry& g = info.geometry;
  g.ValidateOrThrow();
  if (image.rows != g.rows || image.cols != g.columns)
    throw std::invalid_argument("WriteXrayDicom: the image is " + std::to_string(image.cols) + "x" +
                                std::to_string(image.rows) + ", the geometry " + std::to_string(g.columns) + "x" +
                                std::to_string(g.rows));
  cv::Mat px;
  if (image.type() == CV_8UC1) {
    image.convertTo(px, CV_16UC1, 257.0);  // the full 16-bit range
  } else if (image.type() == CV_16UC1) {
    px = image.isContinuous() ? image : image.clone();
  } else {
    throw std::invalid_argument("WriteXrayDicom: the image must be CV_8UC1 or CV_16UC1");
  }

  gdcm::ImageWriter w;
  gdcm::Image& im = w.GetImage();
  im.SetNumberOfDimensions(2);
  im.SetDimension(0, static_cast<unsigned int>(g.columns));
  im.SetDimension(1, static_cast<unsigned int>(g.rows));
  im.SetPixelFormat(gdcm::PixelFormat(gdcm::PixelFormat::UINT16));
  im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
  im.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
  // Row spacing first, then column spacing, in mm, at the detector.
  im.SetSpacing(0, g.detector_width_m / g.columns * 1e3);
  im.SetSpacing(1, g.detector_height_m / g.rows * 1e3);
  gdcm::DataElement pixels(gdcm::Tag(0x7fe0, 0x0010));
  pixels.SetByteValue(reinterpret_cast<const char*>(px.data), static_cast<uint32_t>(px.total() * px.elemSize()));
  im.SetDataElement(pixels);

  gdcm::DataSet& ds = w.GetFile().GetDataSet();
  gdcm::UIDGenerator uid;
  const gdcm::MediaStorage ms(gdcm::MediaStorage::XRayRadiofluoroscopingImageStorage);
  {
    gdcm::DataElement de(gdcm::Tag(0x0008, 0x0016));
    const char* sop = gdcm::MediaStorage::GetMSString(ms);
    de.SetByteValue(sop, static_cast<uint32_t>(std::strlen(sop)));
    ds.Replace(de);
  }
  const auto put = [&](uint16_t group, uint16_t element, const std::string& value) {
    gdcm::DataElement de(gdcm::Tag(group, element));
    std::string v = value;
    if (v.size() % 2) v.push_back(' ');  // DICOM values have even length
    de.SetByteValue(v.data(), static_cast<uint32_t>(v.size()));
    ds.Replace(de);
  };
  char date[16], tm[16];
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::strftime(date, sizeof(date), "%Y%m%d", &utc);
  std::strftime(tm, sizeof(tm), "%H%M%S", &utc);
  put(0x0028, 0x0004, "MONOCHROME2");   // also in the data set: GDCM's spacing helper reads it there
  put(0x0008, 0x0018, uid.Generate());  // SOP Instance UID
  put(0x0008, 0x0020, date);            // Study Date
  put(0x0008, 0x0030, tm);
  put(0x0008, 0x0060, "RF");
  put(0x0008, 0x0070, "kwsim");
  put(0x0008, 0x103e, info.series_description);
  put(0x0010, 0x0010, info.patient_name);
  put(0x0010, 0x0020, info.patient_id);
  put(0x0020, 0x000d, uid.Generate());  // Study Instance UID
  put(0x0020, 0x000e, uid.Generate());  // Series Instance UID
  put(0x0020, 0x0013, std::to_string(info.shot_number));
  const auto decimal = [](double v) {
    char b[32];
    std::snprintf(b, sizeof(b), "%.6g", v);
    return std::string(b);
  };
  put(0x0018, 0x1110, decimal(g.source_detector_m * 1e3));   // Distance Source to Detector, mm
  put(0x0018, 0x1111, decimal(g.source_isocentre_m * 1e3));  // Distance Source to Patient, mm
  put(0x0018, 0x1164, decimal(g.detector_height_m / g.rows * 1e3) + "\\" + decimal(g.detector_width_m / g.columns * 1e3));
  put(0x0018, 0x1510, decimal(g.angles.primary_deg));    // Positioner Primary Angle (LAO +)
  put(0x0018, 0x1511, decimal(g.angles.secondary_deg));  // Positioner Secondary Angle (CRAN +)
  put(0x0018, 0x1150, std::to_string(static_cast<long>(info.exposure_s * 1e3 + 0.5)));  // Exposure Time, ms
  put(0x0018, 0x0060, "60");                              // KVP: the attenuation model's ~60 keV
  w.SetFileName(path.string().c_str());
  if (!w.Write()) throw std::runtime_error("WriteXrayDicom: GDCM could not write " + path.string());
}

}  // namespace kwsim::xray
