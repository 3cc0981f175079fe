#pragma once
// Validation of an OpenNI `.oni` recording before libOniFile (OpenNI2's file driver) reads it.
//
// libOniFile trusts most of what a recording declares: a record's fields size sets how much it
// reads into its fixed 5.76 MB record buffer, property names are hashed with a CRC that indexes
// its table with a sign-extended byte (any byte >= 0x80 in a name is a read gigabytes out of
// bounds), a frame of a node without a codec goes to a null codec, and after any error during
// playback its player thread goes on parsing from the middle of a record. validateOniContainer()
// walks every record the way libOniFile's player does (PlayerNode.cpp, DataRecords.cpp,
// PlayerDevice.cpp of OpenNI2 2.2) and rejects what would crash it or what it would itself
// reject as corrupt.
//
// What it cannot rule out:
//  - Corrupt compressed frame data of a valid size. JPEG: a marker segment longer than the frame
//    makes libOniFile's libjpeg skip callback wrap its byte count, and libjpeg reads past the
//    frame. 16z/16zT: codes that run past the frame's end make the decoder read on through the
//    record buffer until its output is full (usually a dropped frame); table indices beyond a
//    16zT table give wrong depth. Only 8z frames, whose decoder writes without any bound, are
//    decoded here (their size).
//  - Values libOniFile hands on without using them (PS1080 tables and settings such as S2D, D2S,
//    gains), and a field of view or cropping window that does not fit the image: wrong, not
//    unsafe; GeoMR checks the intrinsics and the size of every frame.
//  - Undo positions and seek-table timestamps, used only when seeking, which GeoMR never does
//    (seek-table positions are checked).
//  - The file changing after it was checked, and anything after its end record (never read).

#include <string>

namespace geomr::detail {

/// Checks the recording at `path`: the file header (signature, version, node count), then every
/// record up to the end record (header, sizes against the file and libOniFile's buffers, the node
/// it belongs to, the fields libOniFile decodes from it) and the seek table of every stream.
/// Throws InputError naming the file, the byte offset and what was expected.
void validateOniContainer(const std::string& path);

}  // namespace geomr::detail
