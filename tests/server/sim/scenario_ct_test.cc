// A scenario that names a CT instead of the phantom (issue 13 item 1): the
// "ct" block parsed (calibration, labels, crop, voxel size, named bones),
// the model built from the file with its bones estimated in the hand frame,
// and validation errors naming the scenario file, the JSON path and value.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "server/sim/scenario.h"
#include "server/sim/sim.h"

namespace kwsim::sim {
namespace {

namespace fs = std::filesystem;
constexpr double kMm = 1e-3;

// 0.5 mm voxels, origin (first centre) at 0: a tube along x from 2 to 18 mm,
// radius 3 mm about y = z = 5 mm, 1500 HU cortex over 1 mm, 300 HU core;
// labels 7 in it.
void WriteTube(const fs::path& ct, const fs::path& labels) {
  const int nx = 40, ny = 20, nz = 20;
  std::string hu, lab;
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) {
        const double r = std::hypot(0.5 * y - 5.0, 0.5 * z - 5.0);
        const bool in = 0.5 * x >= 2.0 && 0.5 * x <= 18.0 && r <= 3.0;
        const int16_t v = in ? (r > 2.0 ? 1500 : 300) : -1000, l = in ? 7 : 0;
        hu.append({static_cast<char>(v & 0xff), static_cast<char>((v >> 8) & 0xff)});
        lab.append({static_cast<char>(l & 0xff), static_cast<char>((l >> 8) & 0xff)});
      }
  const std::string hdr = "ObjectType = Image\nNDims = 3\nDimSize = 40 20 20\nElementSpacing = 0.5 0.5 0.5\n"
                          "Offset = 0 0 0\nElementType = MET_SHORT\nElementDataFile = LOCAL\n";
  std::ofstream(ct, std::ios::binary) << hdr << hu;
  std::ofstream(labels, std::ios::binary) << hdr << lab;
}

class ScenarioCt : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kwsim_scenario_ct_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    WriteTube(dir_ / "ct.mha", dir_ / "labels.mha");
    doc_ = nlohmann::json::parse(DefaultScenarioJson());
    doc_.erase("volume");
    doc_["ct"] = {{"file", "ct.mha"},
                  {"calibration", "drr"},
                  {"labels", {{"file", "labels.mha"}, {"tissues", {{"7", "cortical"}}}}},
                  {"bones", {{{"name", "tube"}, {"label", 7}}, {{"name", "tube_box"}, {"region_mm", {{"min", {0, 0, 0}}, {"max", {19, 10, 10}}}}}}}};
    doc_["plan"] = {{"bone", "tube"}, {"entry_mm", {10, 5, 8}}, {"direction", {0, 0, -1}}, {"length_mm", 4}};
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Save(const nlohmann::json& j) {
    const std::string p = (dir_ / "s.json").string();
    std::ofstream(p) << j.dump(2);
    return p;
  }
  std::string ErrorOf(const nlohmann::json& j) {
    const std::string p = Save(j);
    try {
      LoadScenarioFile(p);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "<no error>";
  }

  fs::path dir_;
  nlohmann::json doc_;
};

TEST_F(ScenarioCt, LoadsTheCtAndItsBones) {
  const Scenario s = LoadScenarioFile(Save(doc_));
  EXPECT_EQ(s.ct_file, (dir_ / "ct.mha").string());  // relative to the scenario file
  ASSERT_EQ(s.ct_options.bones.size(), 2u);
  EXPECT_EQ(s.ct_options.labels.tissue_of.at(7), volume::Tissue::kCortical);
  const auto model = MakeSimModel(s);
  EXPECT_EQ(model->pristine.dims_vox(), Eigen::Vector3i(40, 20, 20));
  ASSERT_EQ(model->ct_bones.size(), 2u);
  // Label 7 → cortical everywhere in the tube (the 300 HU core too).
  EXPECT_EQ(model->pristine.LabelAt(s.X_W_hand.Apply(Vec3(10, 5, 5) * kMm)), volume::Tissue::kCortical);
  for (const auto& b : model->ct_bones) {
    SCOPED_TRACE(b.name);
    // In H (= the CT's frame): from x = 2 to 18 mm at y = z = 5 mm, radius 3 mm.
    EXPECT_LT((b.base_m - Vec3(2, 5, 5) * kMm).norm(), 0.3 * kMm);
    EXPECT_LT((b.head_m - Vec3(18, 5, 5) * kMm).norm(), 0.3 * kMm);
    EXPECT_NEAR(b.shaft_radius_m, 3 * kMm, 0.25 * kMm);
  }
  // The labelled tube is all cortical: cortex = radius.
  EXPECT_NEAR(model->ct_bones[0].cortex_thickness_m, model->ct_bones[0].shaft_radius_m, 1e-9);
}

TEST_F(ScenarioCt, ErrorsNameFilePathAndValue) {
  const std::string src = (dir_ / "s.json").string();
  auto expect = [&](const nlohmann::json& j, const std::vector<std::string>& pieces) {
    const std::string msg = ErrorOf(j);
    EXPECT_NE(msg.find(src), std::string::npos) << msg;
    for (const auto& p : pieces) EXPECT_NE(msg.find(p), std::string::npos) << "message: " << msg << "\nmissing: " << p;
  };
  auto j = doc_;
  j["plan"]["bone"] = "femur";
  expect(j, {"/plan/bone", "femur", "tube, tube_box"});
  j = doc_;
  j["plan"].erase("entry_mm");
  expect(j, {"/plan", "entry_mm"});
  j = doc_;
  j["volume"] = {{"phantom", nlohmann::json::object()}};
  expect(j, {"/ct", "not both"});
  j = doc_;
  j["ct"].erase("labels");
  expect(j, {"/ct/bones/0/label", "needs /ct/labels"});
  j = doc_;
  j["ct"]["labels"]["tissues"] = {{"7", "bone"}};
  expect(j, {"/ct/labels/tissues/7", "bone", "unknown tissue"});
  j = doc_;
  j["ct"]["calibration"] = "hounsfield";
  expect(j, {"/ct/calibration", "hounsfield"});
  j = doc_;
  j["ct"]["calibration"] = {{"table", {{0, 1.0}, {-10, 1.1}}}};
  expect(j, {"/ct/calibration/table/1/0", "-10", "increase"});
  j = doc_;
  j["ct"]["format"] = "vtk";
  expect(j, {"/ct/format", "vtk"});
  j = doc_;
  j["ct"]["bones"] = nlohmann::json::array();
  expect(j, {"/ct/bones", "at least one"});
}

}  // namespace
}  // namespace kwsim::sim
