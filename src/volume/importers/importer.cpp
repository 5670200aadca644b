// Format detection and dispatch (importers.h).
#include <cstring>
#include <filesystem>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
#include "volume/importers/voxel_stream.h"

namespace vmdsm::volume {

std::optional<InputFormat> parseInputFormat(std::string_view name) {
    const std::string n = text::lower(name);
    if (n == "auto") return InputFormat::kAuto;
    if (n == "raw") return InputFormat::kRaw;
    if (n == "nrrd" || n == "nhdr") return InputFormat::kNrrd;
    if (n == "mhd" || n == "mha" || n == "metaimage") return InputFormat::kMetaImage;
    if (n == "nifti" || n == "nii") return InputFormat::kNifti;
    if (n == "vtk") return InputFormat::kVtk;
    if (n == "mrc" || n == "ccp4" || n == "map") return InputFormat::kMrc;
    if (n == "tiff" || n == "tif") return InputFormat::kTiff;
    if (n == "vti" || n == "vtkxml") return InputFormat::kVtkXml;
    if (n == "hdf5" || n == "h5") return InputFormat::kHdf5;
    if (n == "dicom" || n == "dcm") return InputFormat::kDicom;
    return std::nullopt;
}

std::string_view inputFormatName(InputFormat f) {
    switch (f) {
        case InputFormat::kAuto: return "auto";
        case InputFormat::kRaw: return "raw";
        case InputFormat::kNrrd: return "nrrd";
        case InputFormat::kMetaImage: return "mhd";
        case InputFormat::kNifti: return "nifti";
        case InputFormat::kVtk: return "vtk";
        case InputFormat::kMrc: return "mrc";
        case InputFormat::kTiff: return "tiff";
        case InputFormat::kVtkXml: return "vti";
        case InputFormat::kHdf5: return "hdf5";
        case InputFormat::kDicom: return "dicom";
    }
    return "unknown";
}

Result<InputFormat> detectFormat(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
        // FILE.h5:/group/dataset names a dataset inside an HDF5 file.
        const size_t at = path.find(":/");
        if (at != std::string::npos && std::filesystem::is_regular_file(path.substr(0, at), ec))
            return InputFormat::kHdf5;
        return fail(path, ": no such file");
    }
    if (std::filesystem::is_directory(path, ec)) {
        // A directory is a stack of slices: which kind, from the names of the files in it.
        for (std::filesystem::directory_iterator it(path, ec), end; !ec && it != end;
             it.increment(ec)) {
            const std::string n = text::lower(it->path().filename().string());
            if (text::endsWith(n, ".tif") || text::endsWith(n, ".tiff")) return InputFormat::kTiff;
        }
        // Else DICOM if it holds a DICOMDIR, a .dcm file or a file with the DICM marker.
        for (std::filesystem::directory_iterator it(path, ec), end; !ec && it != end;
             it.increment(ec)) {
            const std::string n = text::lower(it->path().filename().string());
            if (n == "dicomdir" || text::endsWith(n, ".dcm")) return InputFormat::kDicom;
            if (!it->is_regular_file(ec) || n.empty() || n[0] == '.') continue;
            auto head = text::readFilePrefix(it->path().string(), 132);
            if (head && head->size() == 132 && head->compare(128, 4, "DICM") == 0)
                return InputFormat::kDicom;
        }
        return fail(path, ": is a directory without .tif/.tiff or DICOM files (a directory is "
                          "read as a TIFF stack or a DICOM series)");
    }
    std::string name = text::lower(std::filesystem::path(path).filename().string());
    if (name == "dicomdir") return InputFormat::kDicom;
    if (text::endsWith(name, ".gz")) name.resize(name.size() - 3);
    struct Ext {
        const char* ext;
        InputFormat f;
    };
    static const Ext kExt[] = {
        {".nrrd", InputFormat::kNrrd},  {".nhdr", InputFormat::kNrrd},
        {".mhd", InputFormat::kMetaImage}, {".mha", InputFormat::kMetaImage},
        {".nii", InputFormat::kNifti},  {".hdr", InputFormat::kNifti},
        {".vtk", InputFormat::kVtk},    {".mrc", InputFormat::kMrc},
        {".mrcs", InputFormat::kMrc},   {".map", InputFormat::kMrc},
        {".ccp4", InputFormat::kMrc},   {".raw", InputFormat::kRaw},
        {".tif", InputFormat::kTiff},   {".tiff", InputFormat::kTiff},
        {".vti", InputFormat::kVtkXml},  {".h5", InputFormat::kHdf5},
        {".hdf5", InputFormat::kHdf5},  {".he5", InputFormat::kHdf5},
        {".bin", InputFormat::kRaw},    {".dat", InputFormat::kRaw},
        {".dcm", InputFormat::kDicom},
    };
    for (const Ext& e : kExt)
        if (text::endsWith(name, e.ext)) return e.f;

    // By content.
    bool gz = false;
    auto head = readDecodedPrefix(path, 1024, &gz);
    if (!head) return head.error();
    const std::string& h = *head;
    if (text::startsWith(h, "NRRD000")) return InputFormat::kNrrd;
    if (text::startsWith(h, "# vtk DataFile")) return InputFormat::kVtk;
    if (h.size() >= 348) {
        int32_t sz;
        std::memcpy(&sz, h.data(), 4);
        if ((sz == 348 || int32_t(__builtin_bswap32(uint32_t(sz))) == 348) &&
            (std::memcmp(h.data() + 344, "n+1", 4) == 0 || std::memcmp(h.data() + 344, "ni1", 4) == 0))
            return InputFormat::kNifti;
    }
    if (h.size() >= 212 && std::memcmp(h.data() + 208, "MAP ", 4) == 0) return InputFormat::kMrc;
    if (h.size() >= 4 && (std::memcmp(h.data(), "II*\0", 4) == 0 ||
                          std::memcmp(h.data(), "MM\0*", 4) == 0 ||
                          std::memcmp(h.data(), "II+\0", 4) == 0 ||
                          std::memcmp(h.data(), "MM\0+", 4) == 0))
        return InputFormat::kTiff;
    if (text::startsWith(h, "\x89HDF\r\n\x1a\n")) return InputFormat::kHdf5;
    if (h.size() >= 132 && h.compare(128, 4, "DICM") == 0) return InputFormat::kDicom;
    if (text::startsWith(h, "<?xml") || text::startsWith(h, "<VTKFile")) {
        if (h.find("<VTKFile") != std::string::npos) return InputFormat::kVtkXml;
    }
    for (const char* key : {"ObjectType", "NDims"})
        if (text::startsWith(h, key)) return InputFormat::kMetaImage;
    return fail(path, ": cannot tell the file format from its name or contents; pass --format "
                      "(raw data also needs --dims and --type)");
}

Result<ImportSource> importVolume(const std::string& path, InputFormat f,
                                  const std::optional<RawParams>& raw,
                                  const ImportOptions& options) {
    if (f == InputFormat::kAuto) {
        if (raw) {
            f = InputFormat::kRaw;
        } else {
            auto d = detectFormat(path);
            if (!d) return d.error();
            f = *d;
        }
    }
    if (f == InputFormat::kRaw) {
        if (!raw)
            return fail(path, ": raw data needs its dims and voxel type (--dims X Y Z --type T)");
        return importRaw(path, *raw);
    }
    if (!options.array.empty() && f != InputFormat::kVtkXml && f != InputFormat::kHdf5 &&
        f != InputFormat::kDicom)
        return fail(path, ": --array names a VTK XML array, an HDF5 dataset or a DICOM series, "
                    "but this is a ",
                    inputFormatName(f), " file");
    if (raw)
        return fail(path, ": --dims/--type/--endian/--skip are for raw input, but this is a ",
                    inputFormatName(f), " file whose header gives them");
    // NRRD, MetaImage and VTK headers are text; a whole file gzipped (name.vtk.gz) is not read
    // by their importers (NRRD and MetaImage compress the data instead), so say so.
    auto textHeader = [&](Result<ImportSource> r) -> Result<ImportSource> {
        if (!r && looksGzip(path))
            return fail(r.message(), " (the whole file is gzip-compressed; ",
                        inputFormatName(f), " files are read uncompressed: gunzip it first)");
        return r;
    };
    switch (f) {
        case InputFormat::kNrrd: return textHeader(importNrrd(path));
        case InputFormat::kMetaImage: return textHeader(importMetaImage(path));
        case InputFormat::kNifti: return importNifti(path);
        case InputFormat::kVtk: return textHeader(importVtk(path));
        case InputFormat::kMrc: return importMrc(path);
        case InputFormat::kTiff: return importTiff(path);
        case InputFormat::kVtkXml: return textHeader(importVtkXml(path, options.array));
        case InputFormat::kHdf5: return importHdf5(path, options.array);
        case InputFormat::kDicom: return importDicom(path, options.array);
        default: break;
    }
    return fail(path, ": unknown format");
}

}  // namespace vmdsm::volume
