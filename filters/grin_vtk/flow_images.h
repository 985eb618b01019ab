/// @file flow_images.h
/// @brief Flow images (lib/grin/flow/schlieren.h) as VTK image data, EXR and PNG, named with
/// their units in summary.json (docs/flow-imaging.md).
#pragma once

#include <vtkImageData.h>
#include <vtkSmartPointer.h>

#include <functional>
#include <string>
#include <vector>

#include "grin/flow/flow_grid.h"
#include "grin/flow/schlieren.h"

namespace grin::vtk {

/// A grid of grin/flow/flow_grid.h as VTK image data: origin, spacing, direction matrix (u, v, d)
/// and its arrays (vectors with z = 0). `share`: scalar arrays read the images where `im` holds
/// them (no copy; `im` must outlive the result); otherwise every array is a copy.
vtkSmartPointer<vtkImageData> flowGridToImageData(const flow::FlowGrid& grid, const flow::FlowImages& im,
                                                  bool share = false);
/// The beam grid on the exit plane (flow::beamGrid): one point per beam pixel, origin the centre
/// of pixel (0, 0), spacing the pixel size, direction matrix (u, v, d). Point arrays: Deflection
/// (eps_x, eps_y, 0), ExitShift, DeltaOPL, Interferogram, InterferogramFiniteFringe, Schlieren,
/// ColorSchlieren (RGB), BOSDisplacement (scene units), BOSDisplacementPixels,
/// ShadowgraphJacobian, Background, WarpedBackground, Valid.
vtkSmartPointer<vtkImageData> flowToImageData(const flow::FlowImages& im, const flow::FlowSpec& spec);
/// The shadowgraph screen at distance D behind the exit plane: Shadowgraph (I/I0),
/// ShadowgraphNoise (one sigma), RayCounts.
vtkSmartPointer<vtkImageData> shadowgraphToImageData(const flow::FlowImages& im,
                                                     const flow::FlowSpec& spec);

/// Reads spec.patternFile (a PNG, 8 or 16 bit, grey or RGB: its luminance in [0, 1]) into
/// spec.pattern, spread over patternWidth (the beam's width by default) x patternHeight (by the
/// image's aspect). Nothing without a pattern file. Throws grin::Error naming the file.
/// The file is decoded whole by libpng first: a truncated or damaged PNG is refused with
/// libpng's reason (VTK's reader does not survive some of them).
void loadBackgroundPattern(flow::FlowSpec& spec);

/// The pixels of the PNG at `path` from its header alone (to weigh the memory before reading
/// it). Throws grin::Error naming the file if it is not a readable PNG file.
void pngDimensions(const std::string& path, int& width, int& height);

/// The files writeFlowImages writes into `dir` (to check for existing ones first).
std::vector<std::string> flowImageFiles();

/// Writes every image into `dir` (EXR, VTI with LZ4, PNG figures with title, colour bar and
/// units) and summary.json, the files on the calling task arena's threads; `extra` (a JSON
/// object's text, or empty) is merged into the summary. Each file whole or not at all.
/// `progress(done, total)` after each file. Throws grin::Error.
void writeFlowImages(const flow::FlowImages& im, const flow::FlowSpec& spec, const std::string& dir,
                     const std::string& extra = "",
                     const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace grin::vtk
