/// @file stored_gradient.h
/// @brief grad n kept in a Vec3 grid beside n (the design card's "sparse OpenVDB grids store the
/// refractive index and its gradient"), instead of the derivative of n's own kernel.
///
/// The gradient grid is computed once from n by a stencil the user picks, or given by the user
/// (e.g. a CFD solver's own derivative, written into the .vdb as a Vec3SGrid). Its voxels sit on
/// n's voxels (the same transform), and it is read with n's interpolation: trilinear (8 values a
/// component) or Catmull-Rom tricubic (64), as n is. n still comes from VdbMedium's kernel, and so
/// do the straight stretches, regions and landings (vdb.h). The price of the choice: n and grad n
/// no longer come from one kernel, so they agree only to the stencil's error, and a step reads two
/// grids; `grin bench vdb` measures error against cost, memory and steps per second.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "grin/media/vdb.h"

namespace grin {

/// How grad n is made from the n voxels: central differences of second order,
/// (n[i+1] - n[i-1]) / 2h, or of fourth, (n[i-2] - 8 n[i-1] + 8 n[i+1] - n[i+2]) / 12h.
enum class GradientStencil { Central2, Central4 };
/// "central2" | "central4"; false on another name.
bool parseGradientStencil(const std::string& name, GradientStencil& out);
const char* gradientStencilName(GradientStencil s);

/// Name of the gradient grid `grin convert --gradient` writes beside n.
inline constexpr const char* kGradientGridName = "grad_n";

/// grad n (world units) of an index grid by the stencil, on every voxel whose stencil reaches a
/// voxel that differs from the background (elsewhere 0), in double from reference + the stored
/// values, stored as floats; the transform of n. Named `name`.
openvdb::Vec3SGrid::Ptr gradientGrid(const openvdb::FloatGrid& n, GradientStencil stencil,
                                     const std::string& name = kGradientGridName);

/// Reads Vec3 grid `gridName` from a .vdb file. Throws grin::Error naming the file and the grid
/// (missing, of another type, non-finite values).
openvdb::Vec3SGrid::Ptr readGradientGrid(const std::string& path, const std::string& gridName);

/// Writes several grids into one .vdb file, whole or not at all. Throws grin::Error.
void writeVdbGrids(const std::vector<openvdb::GridBase::ConstPtr>& grids, const std::string& path);

class StoredGradientMedium final : public Medium {
 public:
  /// Throws grin::Error (prefixed by `label`) when the gradient grid's transform is not n's.
  StoredGradientMedium(std::shared_ptr<const VdbMedium> n, openvdb::Vec3SGrid::ConstPtr grad,
                       const std::string& label = "gradient grid");
  ~StoredGradientMedium() override;

  std::string kind() const override { return "vdb+stored_gradient"; }
  bool sample(const Vec3& r, double wavelength, IndexSample& out) const override;
  TransferLimit transferLimit(const RayState& s, const IndexSample& S, double wavelength) const override {
    return mN->transferLimit(s, S, wavelength);
  }
  int region(const Vec3& r) const override { return mN->region(r); }
  double regionLevel(int reg, const Vec3& r) const override { return mN->regionLevel(reg, r); }
  StepResult transfer(const RayState& s0, const IndexSample& S0, double dt,
                      const StepSpec& spec) const override;
  std::size_t memoryBytes() const override;

  /// n by the index kernel, grad n from the gradient grid.
  bool eval(const Vec3& r, IndexSample& out) const;
  /// The stored gradient at r, interpolated.
  Vec3 gradient(const Vec3& r) const;
  const VdbMedium& index() const { return *mN; }
  const openvdb::Vec3SGrid& gradientGrid() const { return *mGrad; }

 private:
  std::shared_ptr<const VdbMedium> mN;
  openvdb::Vec3SGrid::ConstPtr mGrad;
  Vec3 mOrigin;
  Vec3 mInvH{1, 1, 1};  ///< index units per world unit, per axis
  std::uint64_t mId;
};

}  // namespace grin
