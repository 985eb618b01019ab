#include "grin/io/exr.h"

#include <algorithm>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfThreading.h>
#include <ImathBox.h>

#include <mutex>
#include <thread>

#include "grin/error.h"
#include "grin/file.h"

namespace grin {

void writeExr(const std::string& path, int width, int height, const std::vector<ExrChannel>& channels) {
  for (const auto& c : channels)
    if (c.pixels.size() != std::size_t(width) * height)
      throw Error(path + ": channel \"" + c.name + "\" has the wrong number of pixels");
  // ZIP compression of the line blocks on the cores (OpenEXR's pool: none unless asked for).
  static std::once_flag pool;
  std::call_once(pool, [] {
    if (Imf::globalThreadCount() == 0) Imf::setGlobalThreadCount(int(std::max(1u, std::thread::hardware_concurrency())));
  });
  writeAtomically(path, "the EXR file", [&](const std::string& tmp) {
    try {
      Imf::Header header(width, height);
      header.compression() = Imf::ZIP_COMPRESSION;
      // zlib level 1 (OpenEXR's default 4): lossless all the same, written faster.
      header.zipCompressionLevel() = 1;
      Imf::FrameBuffer fb;
      for (const auto& c : channels) {
        header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
        fb.insert(c.name, Imf::Slice(Imf::FLOAT, (char*)c.pixels.data(), sizeof(float),
                                     sizeof(float) * std::size_t(width)));
      }
      Imf::OutputFile out(tmp.c_str(), header);
      out.setFrameBuffer(fb);
      out.writePixels(height);
    } catch (const std::exception& e) {
      throw Error(path + ": cannot write the EXR file: " + e.what());
    }
    return true;
  });
}

std::vector<ExrChannel> readExr(const std::string& path, int& width, int& height) {
  requireRegularFile(path, "an EXR image");  // a FIFO would block the reader for ever
  try {
    Imf::InputFile in(path.c_str());
    const Imath::Box2i dw = in.header().dataWindow();
    width = dw.max.x - dw.min.x + 1;
    height = dw.max.y - dw.min.y + 1;
    std::vector<ExrChannel> out;
    for (auto it = in.header().channels().begin(); it != in.header().channels().end(); ++it)
      out.push_back({it.name(), std::vector<float>(std::size_t(width) * height)});
    Imf::FrameBuffer fb;
    for (auto& c : out) {
      char* base = (char*)c.pixels.data() -
                   (std::ptrdiff_t(dw.min.x) + std::ptrdiff_t(dw.min.y) * width) * std::ptrdiff_t(sizeof(float));
      fb.insert(c.name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * std::size_t(width)));
    }
    in.setFrameBuffer(fb);
    in.readPixels(dw.min.y, dw.max.y);
    return out;
  } catch (const std::exception& e) {
    throw Error(path + ": cannot read the EXR file: " + e.what());
  }
}

}  // namespace grin
