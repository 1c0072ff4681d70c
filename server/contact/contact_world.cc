#include "server/contact/contact_world.h"

#include <BulletCollision/CollisionDispatch/btActivatingCollisionAlgorithm.h>
#include <btBulletCollisionCommon.h>
#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "server/contact/capsule_triangle.h"
#include "server/contact/mesh_prep.h"

namespace kwsim::contact {
namespace {

// Meshes must lie within this distance of the world origin: the tool's
// broadphase box (ToolShape) covers twice that.
constexpr double kWorkspaceHalf_m = 5.0;
// The quantized BVH addresses at most 2^21 triangles per mesh part.
constexpr size_t kMaxTriangles = (size_t{1} << 21) - 1;
btVector3 ToBt(const Vec3& v, double scale) {
  return btVector3(btScalar(v.x() * scale), btScalar(v.y() * scale), btScalar(v.z() * scale));
}
Vec3 FromBt(const btVector3& v, double inv_scale) {
  return Vec3(double(v.x()), double(v.y()), double(v.z())) * inv_scale;
}
btQuaternion ToBt(const Quat& q) {
  return btQuaternion(btScalar(q.x()), btScalar(q.y()), btScalar(q.z()), btScalar(q.w()));
}
Quat FromBt(const btQuaternion& q) { return Quat(double(q.w()), double(q.x()), double(q.y()), double(q.z())); }
btTransform ToBt(const Pose& X, double scale) { return btTransform(ToBt(X.q), ToBt(X.p_m, scale)); }

// World box of a box given in a local frame: centre moved, extents through |R|.
void WorldBox(const Pose& X, const Vec3& lo, const Vec3& hi, Vec3* out_lo, Vec3* out_hi) {
  const Mat3 R = X.q.toRotationMatrix();
  const Vec3 c = X.Apply(0.5 * (lo + hi));
  const Vec3 e = R.cwiseAbs() * (0.5 * (hi - lo));
  *out_lo = c - e;
  *out_hi = c + e;
}

bool BoxesOverlap(const Vec3& a_lo, const Vec3& a_hi, const Vec3& b_lo, const Vec3& b_hi) {
  return (a_lo.array() <= b_hi.array()).all() && (b_lo.array() <= a_hi.array()).all();
}

// The tool compound, reporting a broadphase box over the whole workspace so
// that its broadphase pair with every mesh exists from AddMesh on and is never
// created or destroyed inside Step: a new pair makes Bullet allocate (the
// compound algorithm's arrays). Narrow phase still culls by the children's
// own boxes (btCompoundCollisionAlgorithm tests each child box against the
// mesh box), so the cost is a few box tests per mesh and substep.
class ToolShape final : public btCompoundShape {
 public:
  explicit ToolShape(btScalar half_extent) : btCompoundShape(/*enableDynamicAabbTree=*/true, 32), half_(half_extent) {}
  void getAabb(const btTransform&, btVector3& aabb_min, btVector3& aabb_max) const override {
    aabb_min.setValue(-half_, -half_, -half_);
    aabb_max.setValue(half_, half_, half_);
  }
  void TrueAabb(const btTransform& t, btVector3* aabb_min, btVector3* aabb_max) const {
    btCompoundShape::getAabb(t, *aabb_min, *aabb_max);
  }

 private:
  btScalar half_;
};

// Dispatcher with pre-sizable manifold list and our own breaking threshold
// (Bullet's default scales with the shapes' bounding spheres: millimetres
// here, which would keep stale points on a curved bone).
class Dispatcher final : public btCollisionDispatcher {
 public:
  explicit Dispatcher(btCollisionConfiguration* config) : btCollisionDispatcher(config) {}
  void Reserve(int manifolds) { m_manifoldsPtr.reserve(manifolds); }
  void set_breaking_threshold(btScalar t) { breaking_ = t; }
  // While the contact world warms up its pairs (WarmUp): the algorithms are
  // created and their arrays sized, the triangles are not looked at.
  bool warming_up = false;
  btPersistentManifold* getNewManifold(const btCollisionObject* b0, const btCollisionObject* b1) override {
    btPersistentManifold* m = btCollisionDispatcher::getNewManifold(b0, b1);
    m->setContactBreakingThreshold(breaking_);
    return m;
  }

 private:
  btScalar breaking_ = 0.1f;
};

// Sequential-impulse solver whose scratch arrays can be sized up front.
class Solver final : public btSequentialImpulseConstraintSolver {
 public:
  void Reserve(int contacts) {
    m_tmpSolverBodyPool.reserve(4);
    m_tmpSolverContactConstraintPool.reserve(contacts);
    m_tmpSolverContactFrictionConstraintPool.reserve(2 * contacts);
    m_tmpSolverContactRollingFrictionConstraintPool.reserve(3 * contacts);
    m_orderTmpConstraintPool.reserve(contacts);
    m_orderFrictionConstraintPool.reserve(2 * contacts);
    m_tmpSolverNonContactConstraintPool.reserve(4);
    m_orderNonContactConstraintPool.reserve(4);
    m_tmpConstraintSizesPool.reserve(4);
  }
};

// A wire capsule of the tool (driller capsules keep user index 0): meshes
// that stop only the driller let it through.
constexpr int kWirePart = 1;

}  // namespace

struct MeshGeometry {
  std::string name;
  std::vector<float> vertices_bt;  // xyz per vertex, Bullet units, mesh frame
  std::vector<int> indices;
  std::unique_ptr<btTriangleIndexVertexArray> array;
  std::unique_ptr<btBvhTriangleMeshShape> shape;
  std::vector<TriangleEdgeInfo> edge_info;  // per Bullet triangle index
  double max_core_depth = 0;                // Bullet units
  MeshInfo info;
  Vec3 local_lo_m = Vec3::Zero(), local_hi_m = Vec3::Zero();
};

void MeshGeometryDeleter::operator()(MeshGeometry* g) const { delete g; }

const MeshInfo& GeometryInfo(const MeshGeometry& geometry) { return geometry.info; }

namespace {

struct MeshEntry {
  std::string name;
  MeshGeometryPtr geo;
  MeshStops stops = MeshStops::kWholeTool;
  std::unique_ptr<btCollisionObject> object;
  Pose X_W;         // where the mesh is now
  Pose X_W_target;  // where SetMeshPose asked it to be
  Vec3 world_lo_m = Vec3::Zero(), world_hi_m = Vec3::Zero();  // box at X_W
  // Within a tick: moving from X_W to X_W_end across the substeps; the box
  // covers both ends.
  bool moving = false;
  Pose X_W_end;
  Vec3 swept_lo_m = Vec3::Zero(), swept_hi_m = Vec3::Zero();

  void SetPose(const Pose& X, double s) {
    X_W = X;
    object->setWorldTransform(ToBt(X, s));
    WorldBox(X_W, geo->local_lo_m, geo->local_hi_m, &world_lo_m, &world_hi_m);
  }
};

bool SamePose(const Pose& a, const Pose& b) { return a.p_m == b.p_m && a.q.coeffs() == b.q.coeffs(); }

// Narrow phase of one tool capsule against one mesh: Bullet's BVH finds the
// triangles near the capsule's core, CapsuleTriangleContacts makes the
// contact points, which go straight into this pair's persistent manifold
// (body 0 the tool, body 1 the mesh, normal on the mesh toward the tool).
// Registered for (capsule, triangle mesh); the compound algorithm of the tool
// creates one per child near a mesh, from Bullet's pool.
class CapsuleMeshAlgorithm final : public btActivatingCollisionAlgorithm {
 public:
  CapsuleMeshAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper* w0,
                       const btCollisionObjectWrapper* w1, bool swapped)
      : btActivatingCollisionAlgorithm(ci, w0, w1), swapped_(swapped) {
    const btCollisionObjectWrapper* capsule = swapped ? w1 : w0;
    const btCollisionObjectWrapper* mesh = swapped ? w0 : w1;
    manifold_ = m_dispatcher->getNewManifold(capsule->getCollisionObject(), mesh->getCollisionObject());
  }
  ~CapsuleMeshAlgorithm() override {
    if (manifold_) m_dispatcher->releaseManifold(manifold_);
  }

  void processCollision(const btCollisionObjectWrapper* w0, const btCollisionObjectWrapper* w1, const btDispatcherInfo&,
                        btManifoldResult*) override {
    const btCollisionObjectWrapper* capsule_w = swapped_ ? w1 : w0;
    const btCollisionObjectWrapper* mesh_w = swapped_ ? w0 : w1;
    const auto* capsule = static_cast<const btCapsuleShape*>(capsule_w->getCollisionShape());
    const auto* mesh = static_cast<const btBvhTriangleMeshShape*>(mesh_w->getCollisionShape());
    const auto* entry = static_cast<const MeshEntry*>(mesh_w->getCollisionObject()->getUserPointer());
    if (static_cast<const Dispatcher*>(m_dispatcher)->warming_up) return;
    if (entry->stops == MeshStops::kDrillerOnly && capsule->getUserIndex() == kWirePart) {
      manifold_->clearManifold();  // the wire passes through
      return;
    }
    const btTransform& X_W_mesh = mesh_w->getWorldTransform();
    const btTransform X_mesh_capsule = X_W_mesh.inverse() * capsule_w->getWorldTransform();
    btVector3 half(0, 0, 0);
    half[capsule->getUpAxis()] = capsule->getHalfHeight();

    Query q;
    q.a = FromBt(X_mesh_capsule * (-half), 1.0);
    q.b = FromBt(X_mesh_capsule * half, 1.0);
    q.radius = double(capsule->getRadius());
    q.max_distance = double(manifold_->getContactBreakingThreshold());
    // The core may lie this far under a face before the face counts as the
    // far side of the solid: the radius, but never more than 2 mm (a fat
    // driller must not take a bone's underside for its top).
    q.max_depth = std::min(q.radius, entry->geo->max_core_depth);
    q.edges = entry->geo->edge_info.data();
    q.X_W_mesh = &X_W_mesh;
    q.tool = capsule_w->getCollisionObject();
    q.mesh = mesh_w->getCollisionObject();
    q.manifold = manifold_;
    q.child = capsule_w->m_index;
    q.friction = btScalar(std::clamp(q.tool->getFriction() * q.mesh->getFriction(), btScalar(0), btScalar(10)));
    const btScalar pad = btScalar(q.radius + q.max_distance);
    btVector3 lo = ToBt(q.a.cwiseMin(q.b), 1.0) - btVector3(pad, pad, pad);
    btVector3 hi = ToBt(q.a.cwiseMax(q.b), 1.0) + btVector3(pad, pad, pad);
    mesh->processAllTriangles(&q, lo, hi);
    for (int i = 0; i < q.count; ++i) q.Insert(q.found[i], q.found_index[i], q.found_part[i]);
    manifold_->refreshContactPoints(q.tool->getWorldTransform(), q.mesh->getWorldTransform());
  }
  btScalar calculateTimeOfImpact(btCollisionObject*, btCollisionObject*, const btDispatcherInfo&,
                                 btManifoldResult*) override {
    return 1;
  }
  void getAllContactManifolds(btManifoldArray& manifolds) override {
    if (manifold_) manifolds.push_back(manifold_);
  }

  struct CreateFunc final : btCollisionAlgorithmCreateFunc {
    btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* w0,
                                                   const btCollisionObjectWrapper* w1) override {
      void* mem = ci.m_dispatcher1->allocateCollisionAlgorithm(int(sizeof(CapsuleMeshAlgorithm)));
      return new (mem) CapsuleMeshAlgorithm(ci, w0, w1, m_swapped);
    }
  };

 private:
  // Per-triangle callback; lives on the stack of processCollision.
  struct Query final : btTriangleCallback {
    Vec3 a, b;  // core segment, mesh frame, Bullet units
    double radius = 0, max_distance = 0, max_depth = 0;
    const TriangleEdgeInfo* edges = nullptr;
    const btTransform* X_W_mesh = nullptr;
    const btCollisionObject* tool = nullptr;
    const btCollisionObject* mesh = nullptr;
    btPersistentManifold* manifold = nullptr;
    int child = -1;
    btScalar friction = 0;

    // Contacts of all triangles are gathered first and merged: neighbouring
    // triangles report points within the merge distance of each other (e.g.
    // the deepest one and, from the next triangle, one higher up the core),
    // and inserted one by one the manifold would keep whichever came last.
    static constexpr int kMaxFound = 16;
    CapsuleContact found[kMaxFound];
    int found_index[kMaxFound] = {};
    int found_part[kMaxFound] = {};
    int count = 0;

    void processTriangle(btVector3* tri, int part, int index) override {
      const Vec3 v[3] = {FromBt(tri[0], 1.0), FromBt(tri[1], 1.0), FromBt(tri[2], 1.0)};
      CapsuleContact c[kMaxCapsuleTriangleContacts];
      const int n = CapsuleTriangleContacts(a, b, radius, v, edges[index], max_distance, max_depth, c);
      const double merge2 = max_distance * max_distance;
      for (int i = 0; i < n; ++i) {
        int slot = -1;
        for (int j = 0; j < count && slot < 0; ++j)
          if ((found[j].p_surface - c[i].p_surface).squaredNorm() <= merge2) slot = j;
        if (slot < 0 && count < kMaxFound) {
          slot = count++;
        } else if (slot < 0) {  // full: compete with the shallowest
          slot = 0;
          for (int j = 1; j < count; ++j)
            if (found[j].distance > found[slot].distance) slot = j;
          if (!(c[i].distance < found[slot].distance)) continue;
        } else if (!(c[i].distance < found[slot].distance)) {
          continue;  // a deeper one is already there
        }
        found[slot] = c[i];
        found_index[slot] = index;
        found_part[slot] = part;
      }
    }

    void Insert(const CapsuleContact& c, int index, int part) {
      const btVector3 p_B_W = *X_W_mesh * ToBt(c.p_surface, 1.0);
      const btVector3 n_W = X_W_mesh->getBasis() * ToBt(c.normal, 1.0);
      const btScalar d = btScalar(c.distance);
      const btVector3 p_A_W = p_B_W + n_W * d;
      btManifoldPoint pt(tool->getWorldTransform().invXform(p_A_W), ToBt(c.p_surface, 1.0), n_W, d);
      pt.m_positionWorldOnA = p_A_W;
      pt.m_positionWorldOnB = p_B_W;
      pt.m_combinedFriction = friction;
      pt.m_combinedRestitution = 0;
      pt.m_index0 = child;
      pt.m_partId1 = part;
      pt.m_index1 = index;
      const int slot = manifold->getCacheEntry(pt);
      if (slot >= 0)
        manifold->replaceContactPoint(pt, slot);
      else
        manifold->addManifoldPoint(pt);
    }
  };

  btPersistentManifold* manifold_ = nullptr;
  bool swapped_;
};

}  // namespace

MeshGeometryPtr BuildMeshGeometry(const ContactModel& model, const TriangleMeshView& mesh, const std::string& name) {
  const double s = model.bullet_units_per_m;
  PreparedMesh prep = PrepareMesh(mesh, name, model.sharp_edge_angle_rad);
  if (prep.info.triangles > kMaxTriangles)
    ThrowMeshError(name, std::to_string(prep.info.triangles) + " triangles: at most " + std::to_string(kMaxTriangles));
  MeshGeometryPtr g(new MeshGeometry);
  g->name = name;
  g->info = prep.info;
  g->local_lo_m = prep.lo_m;
  g->local_hi_m = prep.hi_m;
  g->vertices_bt.resize(3 * prep.vertices_m.size());
  for (size_t i = 0; i < prep.vertices_m.size(); ++i)
    for (int k = 0; k < 3; ++k) g->vertices_bt[3 * i + size_t(k)] = float(prep.vertices_m[i][k] * s);
  g->indices.assign(prep.indices.begin(), prep.indices.end());
  g->edge_info = std::move(prep.edges);
  g->max_core_depth = 2e-3 * s;

  btIndexedMesh part;
  part.m_numTriangles = int(prep.info.triangles);
  part.m_triangleIndexBase = reinterpret_cast<const unsigned char*>(g->indices.data());
  part.m_triangleIndexStride = 3 * sizeof(int);
  part.m_numVertices = int(prep.vertices_m.size());
  part.m_vertexBase = reinterpret_cast<const unsigned char*>(g->vertices_bt.data());
  part.m_vertexStride = 3 * sizeof(float);
  part.m_vertexType = PHY_FLOAT;
  g->array = std::make_unique<btTriangleIndexVertexArray>();
  g->array->addIndexedMesh(part, PHY_INTEGER);
  g->shape = std::make_unique<btBvhTriangleMeshShape>(g->array.get(), /*useQuantizedAabbCompression=*/true);
  // The margin only pads the mesh's bounding box (the capsule narrow phase
  // does not use it): the compound algorithm drops a child's pair when
  // their boxes stop overlapping, and a flat mesh's box has zero thickness,
  // so a tool resting on it would flicker in and out of contact.
  g->shape->setMargin(btScalar(model.contact_breaking_m * s));
  return g;
}

struct ContactWorld::Impl {
  ContactModel model;
  double s = 1000.0;  // Bullet units per metre
  double inv_s = 1e-3;
  double wire_length_m = 0.0, wire_diameter_m = 0.0;
  double bounding_radius_m = 0.0, max_travel_m = 0.0;
  Vec3 tool_lo_m = Vec3::Zero(), tool_hi_m = Vec3::Zero();  // tool frame, true box
  ContactState st;

  CapsuleMeshAlgorithm::CreateFunc capsule_mesh, mesh_capsule;  // outlive the dispatcher
  std::unique_ptr<btDefaultCollisionConfiguration> config;
  std::unique_ptr<Dispatcher> dispatcher;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btCollisionWorld> world;
  std::unique_ptr<Solver> solver;
  btContactSolverInfo info;
  std::unique_ptr<ToolShape> tool_shape;
  std::vector<std::unique_ptr<btCollisionShape>> tool_children;
  std::unique_ptr<btRigidBody> body;
  std::vector<std::unique_ptr<MeshEntry>> meshes;
  std::vector<btPersistentManifold*> manifold_buf;  // sized by Reserve()

  // What the last substep's contact points say.
  struct Contacts {
    bool impulse = false;
    bool touching = false;
    int count = 0;
    double max_penetration_m = 0.0;
    double closest_m = 0.0;
    Vec3 p_W_m = Vec3::Zero();
    Vec3 n_W = Vec3::Zero();
  };

  Impl(const ContactModel& m, double wire_length, double wire_diameter) : model(m) {
    model.ValidateOrThrow();
    ValidateWireOrThrow(wire_length, wire_diameter);
    s = model.bullet_units_per_m;
    inv_s = 1.0 / s;
    btDefaultCollisionConstructionInfo cci;
    cci.m_customCollisionAlgorithmMaxElementSize = int(sizeof(CapsuleMeshAlgorithm));
    config = std::make_unique<btDefaultCollisionConfiguration>(cci);
    dispatcher = std::make_unique<Dispatcher>(config.get());
    dispatcher->set_breaking_threshold(btScalar(model.contact_breaking_m * s));
    capsule_mesh.m_swapped = false;
    mesh_capsule.m_swapped = true;
    dispatcher->registerCollisionCreateFunc(CAPSULE_SHAPE_PROXYTYPE, TRIANGLE_MESH_SHAPE_PROXYTYPE, &capsule_mesh);
    dispatcher->registerCollisionCreateFunc(TRIANGLE_MESH_SHAPE_PROXYTYPE, CAPSULE_SHAPE_PROXYTYPE, &mesh_capsule);
    broadphase = std::make_unique<btDbvtBroadphase>();
    world = std::make_unique<btCollisionWorld>(dispatcher.get(), broadphase.get(), config.get());
    // Meshes are static and asleep, so only the tool's box is refreshed.
    world->setForceUpdateAllAabbs(false);
    solver = std::make_unique<Solver>();
    info.m_numIterations = model.solver_iterations;
    info.m_restitution = 0;
    // Every penetration is resolved by split impulse (position only), never
    // by Baumgarte velocity that would push the tool off with energy gained.
    info.m_splitImpulse = 1;
    info.m_splitImpulsePenetrationThreshold = 0;
    info.m_erp2 = btScalar(model.penetration_erp);
    BuildTool(wire_length, wire_diameter);
  }

  ~Impl() {
    if (body) world->removeCollisionObject(body.get());
    for (auto& e : meshes) world->removeCollisionObject(e->object.get());
  }

  // ---- Non-real-time building ---------------------------------------------

  void BuildTool(double wire_length, double wire_diameter) {
    if (body) world->removeCollisionObject(body.get());
    body.reset();
    tool_shape = std::make_unique<ToolShape>(btScalar(2.0 * kWorkspaceHalf_m * s));
    tool_children.clear();

    // Chains of capsules along z whose core segments abut: their union is
    // one smooth capsule from z_lo to z_hi (caps included), its pieces short
    // enough for tight bounding boxes.
    auto add_chain = [&](double z_lo, double z_hi, double radius, double piece_max, int part) {
      const double core_lo = z_lo + radius, core_hi = z_hi - radius;
      const int n = std::max(1, int(std::ceil((core_hi - core_lo) / piece_max)));
      const double piece = (core_hi - core_lo) / n;
      for (int i = 0; i < n; ++i) {
        auto capsule = std::make_unique<btCapsuleShapeZ>(btScalar(radius * s), btScalar(piece * s));
        capsule->setUserIndex(part);
        const double zc = core_lo + (i + 0.5) * piece;
        tool_shape->addChildShape(btTransform(btQuaternion::getIdentity(), btVector3(0, 0, btScalar(zc * s))),
                                  capsule.get());
        tool_children.push_back(std::move(capsule));
      }
    };
    // The driller: its rounded nose ends at the chuck.
    add_chain(model.chuck_z_m - model.driller_length_m, model.chuck_z_m, model.driller_radius_m,
              model.driller_segment_max_m, 0);
    // The wire, from the chuck to tip_exclusion_m short of its tip.
    const double radius = 0.5 * wire_diameter;
    const double collide_len = wire_length - model.tip_exclusion_m;
    const bool has_wire = wire_length > 0.0 && collide_len > 2.0 * radius;
    if (has_wire) add_chain(model.chuck_z_m, model.chuck_z_m + collide_len, radius, model.wire_segment_max_m, kWirePart);
    wire_length_m = wire_length;
    wire_diameter_m = wire_length > 0.0 ? wire_diameter : 0.0;

    btVector3 lo, hi;
    tool_shape->TrueAabb(btTransform::getIdentity(), &lo, &hi);
    tool_lo_m = FromBt(lo, inv_s);
    tool_hi_m = FromBt(hi, inv_s);
    bounding_radius_m = 0.0;
    for (int c = 0; c < 8; ++c) {
      const Vec3 corner((c & 1) ? tool_hi_m.x() : tool_lo_m.x(), (c & 2) ? tool_hi_m.y() : tool_lo_m.y(),
                        (c & 4) ? tool_hi_m.z() : tool_lo_m.z());
      bounding_radius_m = std::max(bounding_radius_m, corner.norm());
    }
    max_travel_m = model.substep_travel_fraction * (has_wire ? radius : model.driller_radius_m);

    const double I_bt = model.body_inertia_kgm2 * s * s;
    btRigidBody::btRigidBodyConstructionInfo ci(btScalar(model.body_mass_kg), nullptr, tool_shape.get(),
                                                btVector3(btScalar(I_bt), btScalar(I_bt), btScalar(I_bt)));
    ci.m_friction = btScalar(model.friction);
    ci.m_rollingFriction = 0;
    ci.m_spinningFriction = 0;
    ci.m_restitution = 0;
    ci.m_linearDamping = 0;
    ci.m_angularDamping = 0;
    body = std::make_unique<btRigidBody>(ci);
    mass_h_s = -1.0;  // SetEffectiveMass on the first substep
    body->setFlags(0);  // no gyroscopic term: the inertia is isotropic
    body->setActivationState(DISABLE_DEACTIVATION);
    body->setWorldTransform(ToBt(st.X_W_body, s));
    body->updateInertiaTensor();
    world->addCollisionObject(body.get(), btBroadphaseProxy::DefaultFilter, btBroadphaseProxy::AllFilter);
    Reserve();
    WarmUp();
  }

  std::unique_ptr<MeshEntry> BuildMesh(MeshGeometryPtr geo, const Pose& X_W, const std::string& name,
                                       MeshStops stops) const {
    if (!AllFinite(X_W) || !(X_W.q.norm() > 0.5)) ThrowMeshError(name, "pose is not finite");
    auto e = std::make_unique<MeshEntry>();
    e->name = name;
    e->stops = stops;
    e->geo = std::move(geo);
    e->X_W = {X_W.p_m, X_W.q.normalized()};
    e->X_W_target = e->X_W;
    WorldBox(e->X_W, e->geo->local_lo_m, e->geo->local_hi_m, &e->world_lo_m, &e->world_hi_m);
    if ((e->world_lo_m.array() < -kWorkspaceHalf_m).any() || (e->world_hi_m.array() > kWorkspaceHalf_m).any()) {
      std::ostringstream msg;
      msg << "bounding box [" << e->world_lo_m.transpose() << "] .. [" << e->world_hi_m.transpose()
          << "] m: must lie within +-" << kWorkspaceHalf_m << " m of the world origin";
      ThrowMeshError(name, msg.str());
    }
    e->object = std::make_unique<btCollisionObject>();
    e->object->setCollisionShape(e->geo->shape.get());
    e->object->setWorldTransform(ToBt(e->X_W, s));
    e->object->setFriction(1);  // multiplied with the tool's: the tool's friction is the pair's
    e->object->setRestitution(0);
    e->object->setCollisionFlags(btCollisionObject::CF_STATIC_OBJECT);
    e->object->setUserPointer(e.get());  // CapsuleMeshAlgorithm finds the edge info
    // Asleep: with setForceUpdateAllAabbs(false) its box is never recomputed
    // (the tool's broadphase box covers the workspace, see ToolShape).
    e->object->setActivationState(ISLAND_SLEEPING);
    return e;
  }

  void AddToWorld(MeshEntry* e) {
    world->addCollisionObject(e->object.get(), btBroadphaseProxy::StaticFilter,
                              btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter);
  }

  // Sizes every array the step may grow: one manifold per (tool child, mesh)
  // pair, four points each.
  void Reserve() {
    const int pairs = tool_shape->getNumChildShapes() * std::max<int>(1, int(meshes.size())) + 8;
    dispatcher->Reserve(pairs);
    manifold_buf.assign(size_t(pairs), nullptr);
    solver->Reserve(4 * pairs);
  }

  // Runs the collision pipeline once with the tool overlapping each mesh's
  // box and once clear of it, so that the broadphase pairs, the compound
  // algorithms and their scratch arrays exist before the first Step (they
  // allocate on first use). Leaves no contact behind.
  // `only` >= 0: just that mesh's pairs are new (ReplaceMesh).
  void WarmUp(int only = -1) {
    dispatcher->warming_up = true;
    const btTransform saved = body->getWorldTransform();
    for (size_t i = 0; i < meshes.size(); ++i) {
      if (only >= 0 && size_t(only) != i) continue;
      auto& e = meshes[i];
      const Vec3 centre = 0.5 * (e->world_lo_m + e->world_hi_m);
      body->setWorldTransform(btTransform(ToBt(st.X_W_body.q), ToBt(centre, s)));
      world->performDiscreteCollisionDetection();
      world->performDiscreteCollisionDetection();
    }
    body->setWorldTransform(saved);
    // A few passes: the broadphase moves sleeping proxies to its static tree
    // over its first frames.
    for (int i = 0; i < 4; ++i) world->performDiscreteCollisionDetection();
    dispatcher->warming_up = false;
    ClearManifolds();
  }

  void ClearManifolds() {
    for (int i = 0; i < dispatcher->getNumManifolds(); ++i) dispatcher->getManifoldByIndexInternal(i)->clearManifold();
  }

  // ---- Real-time ---------------------------------------------------------------

  // The solver sees the body with the mass (and inertia) of the implicit
  // coupling step, m + h B_T + h² K_T (I + h B_R + h² K_R): the contact
  // impulses then balance the coupling's force and torque exactly at rest.
  // With the bare m and I the rest state would be off by the ratio of the
  // two effective-mass factors (~1 % of the torque with the defaults).
  double mass_h_s = -1.0;
  void SetEffectiveMass(double h_s) {
    const double m_eff = model.body_mass_kg + h_s * model.b_trans_Nspm + h_s * h_s * model.k_trans_Npm;
    const double I_eff =
        (model.body_inertia_kgm2 + h_s * model.b_rot_Nmsprad + h_s * h_s * model.k_rot_Nmprad) * s * s;
    body->setMassProps(btScalar(m_eff), btVector3(btScalar(I_eff), btScalar(I_eff), btScalar(I_eff)));
    body->updateInertiaTensor();
    mass_h_s = h_s;
  }

  void ResetTo(const Pose& X) {
    st.X_W_body = X;
    st.V_W_body = Twist{};
    st.X_W_device_prev = X;
    st.mode = BodyMode::kCarried;
    st.has_device_pose = true;
    body->setWorldTransform(ToBt(X, s));
    ClearManifolds();
  }

  // Box the tool sweeps moving from a to b: its boxes at both ends, widened
  // by what the rotation between them sweeps beyond those, and by the contact
  // distance.
  void ToolSweptBox(const Pose& a, const Pose& b, Vec3* lo, Vec3* hi) const {
    Vec3 a_lo, a_hi, b_lo, b_hi;
    WorldBox(a, tool_lo_m, tool_hi_m, &a_lo, &a_hi);
    WorldBox(b, tool_lo_m, tool_hi_m, &b_lo, &b_hi);
    const double angle_rad = RotationVector(b.q * a.q.conjugate()).norm();
    const double pad_m = angle_rad * bounding_radius_m + model.contact_breaking_m + 1e-3;
    *lo = a_lo.cwiseMin(b_lo) - Vec3::Constant(pad_m);
    *hi = a_hi.cwiseMax(b_hi) + Vec3::Constant(pad_m);
  }

  // Plans this tick's motion of the meshes that SetMeshPose moved: a mesh
  // clear of the tool's swept box jumps to its target; one near the tool
  // approaches it at no more than mesh_max_speed_mps (measured at the tool)
  // and moves across the substeps. Returns the largest travel, at the tool,
  // of a moving mesh this tick; sets *any_near if some mesh (moving or not)
  // is near the tool.
  double PlanMeshes(const Vec3& tool_lo, const Vec3& tool_hi, double dt_s, bool* any_near) {
    double travel_m = 0.0;
    *any_near = false;
    const Vec3 p_tool = st.X_W_body.p_m;
    for (auto& e : meshes) {
      e->moving = false;
      e->swept_lo_m = e->world_lo_m;
      e->swept_hi_m = e->world_hi_m;
      if (!SamePose(e->X_W, e->X_W_target)) {
        Vec3 t_lo, t_hi;
        WorldBox(e->X_W_target, e->geo->local_lo_m, e->geo->local_hi_m, &t_lo, &t_hi);
        if (!BoxesOverlap(tool_lo, tool_hi, e->world_lo_m.cwiseMin(t_lo), e->world_hi_m.cwiseMax(t_hi))) {
          e->SetPose(e->X_W_target, s);
        } else {
          const double lever_m = (p_tool - e->X_W.p_m).norm() + bounding_radius_m;
          const double t_m = PoseTravel_m(e->X_W, e->X_W_target, lever_m);
          const double allowed_m = model.mesh_max_speed_mps * dt_s;
          e->X_W_end = t_m > allowed_m ? InterpolatePose(e->X_W, e->X_W_target, allowed_m / t_m) : e->X_W_target;
          e->moving = true;
          travel_m = std::max(travel_m, std::min(t_m, allowed_m));
          Vec3 e_lo, e_hi;
          WorldBox(e->X_W_end, e->geo->local_lo_m, e->geo->local_hi_m, &e_lo, &e_hi);
          e->swept_lo_m = e->world_lo_m.cwiseMin(e_lo);
          e->swept_hi_m = e->world_hi_m.cwiseMax(e_hi);
        }
      }
      if (BoxesOverlap(tool_lo, tool_hi, e->swept_lo_m, e->swept_hi_m)) *any_near = true;
    }
    return travel_m;
  }

  void FinishMeshMotion() {
    for (auto& e : meshes)
      if (e->moving) {
        e->SetPose(e->X_W_end, s);
        e->moving = false;
      }
  }

  // One substep of Bullet: contacts found at pose X, the solver changes V
  // (and X, by split impulse, for penetration). Returns what the contacts
  // say; does not integrate.
  Contacts CollideAndSolve(Pose* X, Twist* V, double h_s) {
    if (h_s != mass_h_s) SetEffectiveMass(h_s);
    const btTransform T = ToBt(*X, s);
    body->setWorldTransform(T);
    body->setInterpolationWorldTransform(T);
    body->setLinearVelocity(ToBt(V->v_mps, s));
    body->setAngularVelocity(ToBt(V->w_radps, 1.0));
    world->performDiscreteCollisionDetection();

    int k = 0;
    const int cap = int(manifold_buf.size());
    for (int i = 0; i < dispatcher->getNumManifolds() && k < cap; ++i) {
      btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
      if (m->getNumContacts() > 0) manifold_buf[size_t(k++)] = m;
    }
    Contacts c;
    if (k == 0) return c;

    info.m_timeStep = btScalar(h_s);
    btCollisionObject* bodies[1] = {body.get()};
    solver->solveGroup(bodies, 1, manifold_buf.data(), k, nullptr, 0, info, nullptr, dispatcher.get());

    V->v_mps = FromBt(body->getLinearVelocity(), inv_s);
    V->w_radps = FromBt(body->getAngularVelocity(), 1.0);
    // Split impulse moved the Bullet transform: carry that (only that) over
    // to the double-precision pose.
    const btTransform& T2 = body->getWorldTransform();
    if (!(T2.getOrigin() == T.getOrigin())) X->p_m += FromBt(T2.getOrigin(), inv_s) - FromBt(T.getOrigin(), inv_s);
    const btQuaternion q1 = T.getRotation(), q2 = T2.getRotation();
    if (!(q1 == q2)) X->q = ((FromBt(q2) * FromBt(q1).conjugate()).normalized() * X->q).normalized();

    c.closest_m = std::numeric_limits<double>::infinity();
    const double tol_m = model.contact_tolerance_m;
    for (int i = 0; i < k; ++i) {
      const btPersistentManifold* m = manifold_buf[size_t(i)];
      const bool mesh_is_b = m->getBody0() == body.get();
      for (int j = 0; j < m->getNumContacts(); ++j) {
        const btManifoldPoint& pt = m->getContactPoint(j);
        const double d_m = double(pt.getDistance()) * inv_s;
        // Pushed: a velocity impulse, or a penetration that split impulse
        // resolves (that one moves the body without any velocity impulse).
        const bool pushed = pt.getAppliedImpulse() > 0 || d_m < -tol_m;
        c.impulse = c.impulse || pushed;
        if (d_m > tol_m && !pushed) continue;
        ++c.count;
        c.max_penetration_m = std::max(c.max_penetration_m, -d_m);
        if (d_m < c.closest_m) {
          c.closest_m = d_m;
          c.p_W_m = FromBt(mesh_is_b ? pt.getPositionWorldOnB() : pt.getPositionWorldOnA(), inv_s);
          c.n_W = FromBt(pt.m_normalWorldOnB, 1.0) * (mesh_is_b ? 1.0 : -1.0);
        }
      }
    }
    c.touching = c.count > 0;
    if (!c.touching) c.closest_m = 0.0;
    return c;
  }

  ContactOutput Step(const Pose& X_dev_in, const Twist& V_dev, double dt_s) {
    ContactOutput out;
    out.X_W_body = st.X_W_body;
    if (!(dt_s > 0.0) || dt_s > model.max_dt_s || !AllFinite(X_dev_in) || !AllFinite(V_dev) ||
        !(X_dev_in.q.norm() > 0.5))
      return out;
    const Pose X_dev{X_dev_in.p_m, X_dev_in.q.normalized()};
    if (!st.has_device_pose) ResetTo(X_dev);
    const Pose X_prev = st.X_W_device_prev;
    const double R = bounding_radius_m;
    const bool start_carried = st.mode == BodyMode::kCarried;

    // Substeps: every tool point moves at most max_travel_m per substep.
    double travel_m;
    if (start_carried) {
      travel_m = PoseTravel_m(st.X_W_body, X_dev, R);
    } else {
      const double own_m = (st.V_W_body.v_mps.norm() + st.V_W_body.w_radps.norm() * R) * dt_s;
      travel_m = std::max(PoseTravel_m(X_prev, X_dev, R), own_m);
    }
    // Meshes moved by SetMeshPose add their travel at the tool.
    Vec3 tool_lo, tool_hi;
    ToolSweptBox(st.X_W_body, X_dev, &tool_lo, &tool_hi);
    bool near = false;
    travel_m += PlanMeshes(tool_lo, tool_hi, dt_s, &near);
    const int n = std::clamp(int(std::ceil(travel_m / max_travel_m)), model.min_substeps, model.max_substeps);
    Pose carry_end = X_dev;
    if (start_carried && travel_m > n * max_travel_m)  // faster than substeps allow: lag behind
      carry_end = InterpolatePose(st.X_W_body, X_dev, n * max_travel_m / travel_m);

    // Free space, far from every mesh: follow the device exactly, skip Bullet.
    if (start_carried && !near) {
      FinishMeshMotion();
      st.X_W_body = X_dev;
      st.V_W_body = V_dev;
      st.X_W_device_prev = X_dev;
      out.X_W_body = X_dev;
      return out;
    }

    const double h = dt_s / n;
    const CouplingGains gains = model.Gains();
    const Twist V_carry = start_carried ? GeodesicTwist(st.X_W_body, carry_end, dt_s) : Twist{};
    bool carried = start_carried;
    Pose X = st.X_W_body;
    Twist V = st.V_W_body;
    Contacts c;
    for (int i = 0; i < n; ++i) {
      const double s_end = double(i + 1) / n;
      for (auto& e : meshes)
        if (e->moving) e->object->setWorldTransform(ToBt(InterpolatePose(e->X_W, e->X_W_end, s_end), s));
      if (carried) {
        V = V_carry;
      } else {
        const Pose X_target = InterpolatePose(X_prev, X_dev, s_end);
        V = ImplicitCouplingTwist(gains, model.body_mass_kg, model.body_inertia_kgm2, X, V, X_target, V_dev, h);
      }
      c = CollideAndSolve(&X, &V, h);
      if (carried && c.impulse) carried = false;  // a contact pushed back: from here on, coupled
      X = IntegratePose(X, V, h);
    }
    FinishMeshMotion();
    out.substeps = n;
    out.in_contact = c.touching;
    out.contact_count = c.count;
    out.max_penetration_m = c.max_penetration_m;
    out.p_W_contact_m = c.p_W_m;
    out.n_W_contact = c.n_W;

    if (carried) {
      // Nothing pushed: the body rode the device path exactly (Eq 1).
      st.X_W_body = carry_end;
      st.V_W_body = V_carry;
      st.mode = BodyMode::kCarried;
    } else {
      st.X_W_body = X;
      st.V_W_body = V;
      Wrench w = CouplingWrenchOnDevice(gains, X_dev, V_dev, X, V);
      const double stretch_N = model.k_trans_Npm * (X.p_m - X_dev.p_m).norm();
      const double twist_Nm = model.k_rot_Nmprad * RotationVector(X.q * X_dev.q.conjugate()).norm();
      const bool relaxed = stretch_N <= model.snap_force_N && w.force_N.norm() <= model.snap_force_N &&
                           twist_Nm <= model.snap_torque_Nm && w.torque_Nm.norm() <= model.snap_torque_Nm;
      if (!c.touching && relaxed) {
        st.X_W_body = X_dev;
        st.V_W_body = V_dev;
        st.mode = BodyMode::kCarried;
        w = Wrench{};
      } else {
        st.mode = BodyMode::kCoupled;
      }
      out.coupling_wrench = w;
    }
    st.X_W_device_prev = X_dev;
    out.X_W_body = st.X_W_body;
    return out;
  }
};

ContactWorld::ContactWorld(const ContactModel& model, double wire_length_m, double wire_diameter_m)
    : impl_(std::make_unique<Impl>(model, wire_length_m, wire_diameter_m)) {}

ContactWorld::~ContactWorld() = default;

int ContactWorld::AddMesh(const TriangleMeshView& mesh, const Pose& X_W_mesh, const std::string& name, MeshStops stops) {
  auto e = impl_->BuildMesh(BuildMeshGeometry(impl_->model, mesh, name), X_W_mesh, name, stops);
  impl_->AddToWorld(e.get());
  impl_->meshes.push_back(std::move(e));
  impl_->Reserve();
  impl_->WarmUp();
  return int(impl_->meshes.size()) - 1;
}

void ContactWorld::ReplaceMesh(int id, const TriangleMeshView& mesh) {
  if (id < 0 || id >= int(impl_->meshes.size()))
    throw std::out_of_range("ContactWorld::ReplaceMesh: id = " + std::to_string(id) + ": no such mesh");
  auto& slot = impl_->meshes[size_t(id)];
  auto e = impl_->BuildMesh(BuildMeshGeometry(impl_->model, mesh, slot->name), slot->X_W, slot->name, slot->stops);
  e->X_W_target = slot->X_W_target;
  impl_->world->removeCollisionObject(slot->object.get());
  slot = std::move(e);
  impl_->AddToWorld(slot.get());
  impl_->Reserve();
  impl_->WarmUp(id);  // the other meshes' pairs with the tool are still there
}

MeshGeometryPtr ContactWorld::SwapMeshGeometry(int id, MeshGeometryPtr next) {
  if (!next || id < 0 || id >= int(impl_->meshes.size())) return next;
  MeshEntry& e = *impl_->meshes[size_t(id)];
  std::swap(e.geo, next);
  e.object->setCollisionShape(e.geo->shape.get());
  WorldBox(e.X_W, e.geo->local_lo_m, e.geo->local_hi_m, &e.world_lo_m, &e.world_hi_m);
  // Points found on the old triangles (their indices and edge flags are
  // the old mesh's) go; the next substep finds the new ones.
  Dispatcher& d = *impl_->dispatcher;
  for (int i = 0; i < d.getNumManifolds(); ++i) {
    btPersistentManifold* m = d.getManifoldByIndexInternal(i);
    if (m->getBody0() == e.object.get() || m->getBody1() == e.object.get()) m->clearManifold();
  }
  return next;
}

void ContactWorld::SetMeshPose(int id, const Pose& X_W_mesh) {
  if (id < 0 || id >= int(impl_->meshes.size()) || !AllFinite(X_W_mesh) || !(X_W_mesh.q.norm() > 0.5)) return;
  impl_->meshes[size_t(id)]->X_W_target = {X_W_mesh.p_m, X_W_mesh.q.normalized()};
}

void ContactWorld::SetTool(double wire_length_m, double wire_diameter_m) {
  ValidateWireOrThrow(wire_length_m, wire_diameter_m);
  impl_->BuildTool(wire_length_m, wire_diameter_m);
}

void ContactWorld::Reset(const Pose& X_W_device) {
  if (!AllFinite(X_W_device) || !(X_W_device.q.norm() > 0.5)) return;
  impl_->ResetTo({X_W_device.p_m, X_W_device.q.normalized()});
}

const MeshInfo& ContactWorld::mesh_info(int id) const {
  if (id < 0 || id >= int(impl_->meshes.size()))
    throw std::out_of_range("ContactWorld::mesh_info: id = " + std::to_string(id) + ": no such mesh");
  return impl_->meshes[size_t(id)]->geo->info;
}

ContactOutput ContactWorld::Step(const Pose& X_W_device, const Twist& V_W_device, double dt_s) {
  return impl_->Step(X_W_device, V_W_device, dt_s);
}

const ContactModel& ContactWorld::model() const { return impl_->model; }
const ContactState& ContactWorld::state() const { return impl_->st; }
int ContactWorld::mesh_count() const { return int(impl_->meshes.size()); }
double ContactWorld::wire_length_m() const { return impl_->wire_length_m; }
double ContactWorld::wire_diameter_m() const { return impl_->wire_diameter_m; }
double ContactWorld::bounding_radius_m() const { return impl_->bounding_radius_m; }
double ContactWorld::max_substep_travel_m() const { return impl_->max_travel_m; }

}  // namespace kwsim::contact
