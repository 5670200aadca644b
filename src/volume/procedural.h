// ProceduralVolume: a volume computed brick by brick from a formula, with no file behind it
//. A DSM node can produce exactly the level-3 bricks it owns; `vmdsm gen`
// writes all of them into a dataset file. docs/generators.md gives every formula.
//
// Kinds (GenSpec::kind):
//   "sphere"          value = offset + scale·(R − |p − c|): a truncated signed distance, high
//                     inside. Isovalue v is the sphere of radius R − (v − offset)/scale around
//                     the volume centre c = ((Dx−1)/2, (Dy−1)/2, (Dz−1)/2).
//   "torus"           value = offset + scale·(r − d), d = distance to the core circle of radius R
//                     around c in the plane z = cz (axis along z). Isovalue v is the torus of
//                     tube radius r − (v − offset)/scale.
//   "marschner-lobb"  the Marschner–Lobb test function (f_M = 6, α = 0.25) sampled on [−1,1]³,
//                     voxel i at −1 + 2i/(D−1); range [0,1] as float32, times the type's scale
//                     (255, 65535, 32767) for integer types.
//   "rm"              a Richtmyer–Meshkov-like mixing layer (docs/design.md): entropy-like values low
//                     below a perturbed interface normal to x, high above it, turbulent
//                     multi-scale structure growing with the timestep 0..270. Seeded.
//
// Voxel coordinates: voxel (x, y, z) sits at the point (x, y, z); field(x, y, z) is the continuous
// function in stored-value units before quantisation (not clamped to the type's range), and
// voxel(x, y, z) = quantise(field(x, y, z)) (integers: round half up and clamp to the type's
// range; float32: rounded to float) is exactly the value fillBrick stores. Bricks are padded
// clamp-to-edge: a padded voxel repeats the nearest real voxel.
//
// Thread safety: a ProceduralVolume is immutable after create(); every const method may be called
// from any number of threads at once. fillBrick is deterministic: the bytes depend only on the
// spec and the brick number, never on thread count or call order (no global state, no std::rand;
// noise comes from a hash of the seed and the lattice point).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "volume/brick_layout.h"
#include "volume/result.h"

namespace vmdsm::volume {

namespace detail {
class Field;
}

// The generator's version: bumped whenever a formula changes, so a file's provenance says which
// formula produced it (a DSM node re-creating bricks from provenance checks it).
inline constexpr int kGeneratorVersion = 2;
inline constexpr int kMaxTimestep = 270;  // the paper's last time step (Table 5)

struct GenSpec {
    std::string kind = "rm";             // "sphere", "torus", "marschner-lobb" ("ml"), "rm"
    Dims3 dims{256, 256, 256};
    VoxelType type = VoxelType::kUint8;
    BrickShape shape{};
    int timestep = kMaxTimestep;         // rm only: 0 (near planar) .. 270 (turbulent)
    uint64_t seed = 1;                   // rm only

    // sphere / torus, in voxels; unset = derived from dims (see resolved()).
    std::optional<double> radius;        // sphere radius, torus major radius
    std::optional<double> minorRadius;   // torus tube radius
    std::optional<double> scale;         // stored value per voxel of distance
    std::optional<double> offset;        // stored value on the surface of radius `radius`
    // marschner-lobb
    double fM = 6.0;
    double alpha = 0.25;

    // Every parameter filled in with the value create() will use (the defaults depend on dims
    // and type): sphere R = 0.375·(min D − 1); torus R = 0.3·(min D − 1), r = 0.1·(min D − 1);
    // scale 4 (uint8), 256 (uint16, int16), 1 (float32); offset 128, 32768, 0, 0.
    GenSpec resolved() const;
    // Canonical kind name ("ml" → "marschner-lobb"), or nullopt if unknown.
    static std::optional<std::string> canonicalKind(const std::string& kind);
    static const std::vector<std::string>& kinds();

    nlohmann::json toJson() const;
    // Reads what toJson (or ProceduralVolume::provenance) wrote; unknown keys are ignored, wrong
    // types and values are reported by key. `what` names the source in messages.
    static Result<GenSpec> fromJson(const nlohmann::json& j, const std::string& what = "spec");
};

class ProceduralVolume {
public:
    // Validates the spec (kind, dims and brick shape via BrickLayout::create, timestep 0..270,
    // radii ≥ 0, scale ≠ 0) and precomputes the field's tables.
    static Result<std::unique_ptr<ProceduralVolume>> create(const GenSpec& spec);
    ~ProceduralVolume();
    ProceduralVolume(const ProceduralVolume&) = delete;
    ProceduralVolume& operator=(const ProceduralVolume&) = delete;

    const BrickLayout& layout() const { return layout_; }
    const GenSpec& spec() const { return spec_; }  // resolved

    // Writes brick b (< layout().numBricks()) into dst, layout().bytesPerBrick() bytes in the
    // layout's in-brick order. Thread-safe; uses per-thread scratch buffers (~0.6 MB for 32³).
    void fillBrick(uint64_t b, void* dst) const;

    // The continuous field at a point in voxel coordinates, in stored-value units (see top).
    double field(double x, double y, double z) const;
    // The stored value of voxel (x, y, z); coordinates past dims() are clamped (padding).
    double voxel(uint64_t x, uint64_t y, uint64_t z) const;
    // Quantises a field value to the stored type (returned as double).
    double quantise(double v) const;

    // The isovalue in the middle of the interesting range: sphere/torus the offset (the surface
    // of `radius`), ml half the type's scale, rm halfway between the two sides.
    double defaultIsovalue() const;
    // kind, generator version, every resolved parameter, seed, timestep (GenSpec::toJson plus
    // "generator"/"generator_version"); GenSpec::fromJson reads it back.
    nlohmann::json provenance() const;

private:
    ProceduralVolume(GenSpec spec, BrickLayout layout, std::unique_ptr<detail::Field> f);

    GenSpec spec_;
    BrickLayout layout_;
    std::unique_ptr<detail::Field> field_;
};

}  // namespace vmdsm::volume
