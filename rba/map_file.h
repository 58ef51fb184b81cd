// A map saved to a file and loaded again (`map.rbamap`): cameras, keyframes with their tree,
// timestamps and names, landmarks, measurements, and the landmarks' binary descriptors where a
// frontend keeps them, in a versioned little-endian binary format.
//
// Layout: the 8 bytes "RBAMAP\r\n", a uint32 format version (kMapFileVersion), a uint64 count
// of the bytes that follow up to the checksum, the sections (cameras, keyframes, landmarks,
// measurements, keyframe names, descriptors, keyframe images) as counts and records, then an
// FNV-1a 64-bit checksum
// of everything before it. Doubles are stored bit for bit, so save, load, save gives the same
// bytes. A file from a newer version, a truncated or corrupt one, or one whose contents break
// the map's rules (a parent after its child, an index out of range, a non-finite value) is
// refused with a message naming the file and what is wrong; nothing is loaded then.
#ifndef RBA_MAP_FILE_H_
#define RBA_MAP_FILE_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rba/map.h"

namespace rba {

// Version 2: the pinhole camera gained k3 (9 parameters); version 1 files (8) are read with k3 = 0.
// Version 3: the keyframe images (version 1 and 2 files are read without them).
inline constexpr uint32_t kMapFileVersion = 3;

struct MapFileContents {
  Map map;
  std::vector<std::string> keyframe_names;  // Empty, or one per keyframe (its image).
  // Empty, or one 256-bit descriptor per landmark with descriptor_valid[i] saying whether
  // landmark i has one (ORB's 32 bytes in memory order).
  std::vector<std::array<uint8_t, 32>> descriptors;
  std::vector<uint8_t> descriptor_valid;
  // Empty, or one encoded image per keyframe (the frontend stores PNG, which it needs to
  // localise against the map again; rba keeps the bytes as they are and never decodes them).
  std::vector<std::string> keyframe_images;
};

// The file's bytes; false with a message when the names or descriptors do not match the map.
bool EncodeMapFile(const MapFileContents& contents, std::string* bytes, std::string* error);
// Decodes bytes read from `name` (used in messages).
bool DecodeMapFile(const std::string& bytes, const std::string& name, MapFileContents* contents,
                   std::string* error);

// Reads and decodes a map file; *contents is changed only on success.
bool ReadMapFile(const std::string& path, MapFileContents* contents, std::string* error);

}  // namespace rba

#endif  // RBA_MAP_FILE_H_
