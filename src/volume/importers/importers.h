// Importers: each reads a volume file's header (never its voxels) and returns the common
// ImportSource description (import_source.h) that the bricker streams from. Every error names
// the file and the reason; every description has passed validateSource (dims within limits,
// uncompressed data sizes matching dims × type). The subset of each format that is supported is
// written down in docs/formats.md; everything outside it is refused with a message that says
// what was found, never misread.
//
//   raw        headerless; dims, sample type, byte order and a byte skip come from the caller.
//              A name ending in .gz means gzip (the skip then counts decompressed bytes).
//   NRRD       .nrrd (attached) and .nhdr (detached "data file"); encodings raw, gzip and
//              ascii; "byte skip" (-1 for raw), "line skip"; spacing from "spacings" or the
//              lengths of "space directions". Other encodings: "unsupported encoding".
//              Dimension 4 with time as the last axis: ImportSource::timesteps volumes.
//   MetaImage  .mhd with ElementDataFile, .mha with ElementDataFile = LOCAL; binary or ASCII,
//              CompressedData (zlib), HeaderSize (-1 = data at the end), MSB byte order.
//   NIfTI-1    .nii, .nii.gz, and .hdr/.img pairs; header in either byte order; datatypes
//              uint8, int8, uint16, int16, uint32, int32, float32, float64; vox_offset honoured;
//              4-D (dim[4] > 1): ImportSource::timesteps volumes (a time series, volumeOf()).
//              scl_slope/scl_inter applied (value_scale.h); the sform (sform_code > 0), else
//              the qform (qform_code > 0), is the index-to-world transform (RAS made LPS).
//   VTK legacy STRUCTURED_POINTS with one SCALARS attribute in POINT_DATA, BINARY (big-endian,
//              as the VTK file-format spec says) or ASCII.
//   MRC/CCP4   modes 0 (int8; uint8 for IMOD files without the signed flag), 1, 2, 6, either
//              byte order (machine stamp), extended header (NSYMBT) skipped, axis order
//              MAPC/MAPR/MAPS = 1,2,3 only; .mrc.gz too.
//   TIFF       libtiff: a multi-page file (pages = z-slices) or a directory of single-page
//              .tif/.tiff files (natural name order); one sample per pixel, 8/16/32-bit
//              integers, 32/64-bit floats; strips or tiles, any codec libtiff decodes; decoded
//              page by page (ImportSource::decoder).
//   VTK XML    expat: .vti ImageData, one piece; a PointData DataArray (by name, else the
//              Scalars attribute, else the first one-component array) in ascii, binary (base64)
//              or appended (raw or base64) format, uncompressed or vtkZLibDataCompressor blocks,
//              header_type UInt32/UInt64, either byte order; streamed block by block.
//   HDF5       the HDF5 C library: a 3-D dataset (FILE.h5:/path, --array, or the file's only
//              3-D dataset) of 8/16/32-bit integers or 32/64-bit floats, contiguous or chunked
//              with any filter the library has; read by hyperslabs of whole z-planes (C order:
//              HDF5 dims [d0, d1, d2] are z, y, x).
//   DICOM      DCMTK: single-frame grey-scale slices of one series (a directory, or the files a
//              DICOMDIR references), ordered by ImagePositionPatient along the slice normal,
//              evenly spaced; RescaleSlope/Intercept applied (integer type when integral, else
//              float32); any transfer syntax DCMTK decodes; decoded slice by slice.
//
// Pure functions of the files they read; safe from any thread.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "volume/importers/import_source.h"

namespace vmdsm::volume {

struct RawParams {
    Dims3 dims{};
    SampleType type = SampleType::kUint8;
    ByteOrder byteOrder = ByteOrder::kLittle;
    uint64_t skip = 0;  // bytes before the first voxel (decompressed bytes for .gz)
    std::optional<Compression> compression;  // default: gzip if the name ends in .gz
};

Result<ImportSource> importRaw(const std::string& path, const RawParams& p);
Result<ImportSource> importNrrd(const std::string& path);
Result<ImportSource> importMetaImage(const std::string& path);
Result<ImportSource> importNifti(const std::string& path);
Result<ImportSource> importVtk(const std::string& path);
Result<ImportSource> importMrc(const std::string& path);
// `path`: a multi-page TIFF file, or a directory of TIFF files.
Result<ImportSource> importTiff(const std::string& path);
// `array`: the PointData array's Name; "" for the default choice above.
Result<ImportSource> importVtkXml(const std::string& path, const std::string& array = "");
// `path`: FILE or FILE:/group/dataset; `dataset` (if not "") must agree with the latter.
Result<ImportSource> importHdf5(const std::string& path, const std::string& dataset = "");
// `path`: a directory holding one series' slices, a DICOMDIR, or a directory with a DICOMDIR.
// `series`: a SeriesInstanceUID or SeriesNumber choosing one of several series; "" for the only
// one.
Result<ImportSource> importDicom(const std::string& path, const std::string& series = "");

enum class InputFormat { kAuto, kRaw, kNrrd, kMetaImage, kNifti, kVtk, kMrc, kTiff, kVtkXml, kHdf5,
                         kDicom };
// "auto", "raw", "nrrd", "mhd" (or "mha", "metaimage"), "nifti", "vtk", "mrc" (or "ccp4"),
// "tiff" (or "tif"), "vti", "hdf5" (or "h5"), "dicom" (or "dcm").
std::optional<InputFormat> parseInputFormat(std::string_view name);
std::string_view inputFormatName(InputFormat f);
// The format of `path`: from its name (.nrrd .nhdr .mhd .mha .nii .nii.gz .hdr .vtk .mrc .map
// .ccp4 .mrcs .tif .tiff .raw ...), else from its first bytes; a directory from the files in it
// (.tif/.tiff: a TIFF stack; a DICOMDIR, .dcm files or files with the DICM marker: a DICOM
// series); a file named DICOMDIR is DICOM; FILE.h5:/dataset is HDF5. Fails, naming the file, if
// neither tells.
Result<InputFormat> detectFormat(const std::string& path);

// What some formats need besides the path: the array to read (a VTK XML PointData array's
// Name, an HDF5 dataset's path, or a DICOM SeriesInstanceUID or SeriesNumber).
struct ImportOptions {
    std::string array;
};

// Detects the format if `f` is kAuto (raw when `raw` is given) and runs its importer. Raw needs
// `raw`; any other format refuses raw parameters rather than ignoring them.
Result<ImportSource> importVolume(const std::string& path, InputFormat f,
                                  const std::optional<RawParams>& raw,
                                  const ImportOptions& options = {});

}  // namespace vmdsm::volume
