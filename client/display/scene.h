// What kwsim-display draws, as plain values (no GL): the snapshot the
// mirror thread hands to the render thread, and the list of things to draw
// built from it — the volume's surfaces at X_WV (the chunks come separately,
// from SurfaceStore), the driller and the wire in its chuck (ToolState), the
// wires left in the bone (Scene, moved with the hand), the plan's entry
// marker and axis. The colours are part of the display's definition (tests
// and screenshots rely on them): see kPalette.
//
// Thread: any; plain values. Not real-time (allocates; ParseHide throws).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "client/core/session_mirror.h"
#include "common/math/spatial.h"
#include "common/mesh/mesh_io.h"
#include "kwsim.h"

namespace kwsim::display {

struct Rgb {
  float r = 0, g = 0, b = 0;
};

// Linear 0..1 colours (no sRGB conversion anywhere: a channel value k/255 is
// written as the byte k).
struct Palette {
  Rgb background{30 / 255.f, 33 / 255.f, 41 / 255.f};
  Rgb bone{1.0f, 1.0f, 0.94f};             // ivory
  Rgb skin{0.93f, 0.72f, 0.60f};
  float skin_alpha = 0.3f;
  Rgb tendon{0.97f, 0.95f, 0.80f};         // white-yellow
  Rgb nerve{0.96f, 0.84f, 0.15f};          // yellow
  Rgb vessel{0.80f, 0.08f, 0.08f};         // artery red
  Rgb driller_body{0.30f, 0.34f, 0.40f};
  Rgb chuck{0.62f, 0.62f, 0.66f};
  Rgb wire{0.80f, 0.82f, 0.86f};           // steel
  Rgb placed_wire{0.70f, 0.74f, 0.82f};
  Rgb entry_marker{1.0f, 0.0f, 1.0f};      // pure magenta (255, 0, 255), unlit
  Rgb plan_axis{0.0f, 1.0f, 0.5f};         // flat green (0, 255, 128), unlit
  double entry_marker_radius_px = 4.0;     // a disc, always on top
  double plan_axis_width_px = 2.0;
};
inline constexpr Palette kPalette{};

// --hide: a comma list of skin, risk, tool, wires, plan, overlay.
struct HideFlags {
  bool skin = false, risk = false, tool = false, wires = false, plan = false, overlay = false;
};
// Throws std::invalid_argument naming the unknown item.
HideFlags ParseHide(std::string_view list);

// The mirror thread's view of the session, copied to the render thread.
struct MirrorSnapshot {
  client::Liveness liveness = client::Liveness::kWaiting;
  bool server_seen = false;
  std::optional<client::SceneInfo> scene;
  Pose X_WV;      // the volume in world now (it follows the tracked hand)
  Pose X_W_hand;  // the hand in world now
  std::optional<kwsim_ToolState> tool;
  std::optional<kwsim_ServerStatus> status;
  std::vector<client::Transition> recent_transitions;  // the last few, oldest first
  uint64_t transitions_total = 0;
  client::SessionMirror::HashCheck hash_check;
  uint64_t newest_edit_seq = 0;
  uint64_t edits_received = 0, edits_verified = 0;
  bool volume_complete = false;
  size_t bricks_received = 0;
  // The surface store holds this attempt's complete volume as of the last
  // poll, and every chunk it rebuilt for it went into the same hand-off.
  bool surfaces_built = false;
  std::string last_error;

  // A point the Scene gives in world, where it is now (moved with the hand).
  Vec3 ToCurrentWorld(const Vec3& p_W) const;
};

struct Cylinder {
  Vec3 a_W = Vec3::Zero(), b_W = Vec3::Zero();  // axis end points (caps)
  double radius_m = 0.0;
  Rgb colour;
};
struct Box {
  Pose X_W;                         // centre and orientation
  Vec3 half_extents_m = Vec3::Zero();
  Rgb colour;
};

// A mesh from a file (FileMeshes), uploaded once (Renderer::AddMesh), placed
// per frame; alpha < 1 is drawn with the translucent skin.
struct MeshPlacement {
  int id = -1;
  Pose X_W;
  Rgb colour;
  float alpha = 1.0f;
};

struct DrawList {
  bool volume = false;  // draw the surfaces, placed at X_WV
  Pose X_WV;
  std::vector<Cylinder> cylinders;  // wires, driller parts
  std::vector<Box> boxes;           // the driller's grip
  std::vector<MeshPlacement> meshes;  // from files (--meshes)
  bool plan = false;
  Vec3 entry_W = Vec3::Zero(), target_W = Vec3::Zero();
};

// The driller, procedural, in the driller frame D (ToolState.driller_pose:
// origin at the chuck, +z along the wire toward its tip): chuck r 5 mm on
// z ∈ [−15, 0] mm, nose r 10 mm on [−35, −15], body r 18 mm on [−150, −35],
// a grip 28 × 34 × 90 mm below the body (along −y_D) centred at z = −110 mm.
void AppendDriller(const Pose& X_W_driller, std::vector<Cylinder>* cylinders, std::vector<Box>* boxes);

// The wire in the chuck: from tip − free_length · axis to the tip, with the
// catalogue diameter of ToolState.wire_id (none without a mounted wire).
std::optional<Cylinder> WireInChuck(const client::SceneInfo& scene, const kwsim_ToolState& tool);

// ---- Meshes from files (kwsim-display --meshes FILE, issue 13 item 2) ----
// The "meshes" block of a scenario file (common/mesh/mesh_spec.h), the same
// file the server reads: the Scene topic has no field for mesh files, and a
// path on the server's machine means nothing on the display's, so the
// display is given the file itself. Units, axes and pose are applied at
// load: the skin and bones in the hand frame H (drawn at the hand's pose
// now), the driller in the driller frame D (drawn at ToolState.driller_pose
// instead of the procedural driller).
struct FileMeshes {
  std::optional<mesh::TriangleMesh> driller, skin;
  std::vector<mesh::TriangleMesh> bones;
};
// Throws std::invalid_argument (the document: file, JSON path) or
// std::runtime_error (a mesh file: its path and fault).
FileMeshes LoadFileMeshes(const std::string& path);
// Where the renderer holds them (-1: none).
struct FileMeshIds {
  int driller = -1, skin = -1;
  std::vector<int> bones;
};

DrawList BuildDrawList(const MirrorSnapshot& s, const HideFlags& hide, const FileMeshIds& files = {});

}  // namespace kwsim::display
