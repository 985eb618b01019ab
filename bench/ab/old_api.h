// The old build's side of ab.cpp: a VdbMedium of the old code, and its tricubic or trilinear
// stepping, behind plain types (the old code lives in namespace grin_old).
#pragma once
#include <openvdb/openvdb.h>

void* oldMake(openvdb::FloatGrid::Ptr grid, bool trilinear);
/// `rays` rays of `nsteps` Sharma steps through transfer() from (r, T) with sample (n, D); the
/// last ray's end point into `end`.
void oldRun(void* medium, int rays, int nsteps, double dt, const double* r, const double* T, double n,
            const double* D, double* end);
