// Writes the inputs of bench/import_bench.sh: one procedural uint16 volume (x fastest) in one
// of the formats `vmdsm brick` imports, each written the plain way its library (or its spec)
// writes it, uncompressed, so the benchmark measures the importer and not a codec:
//   nrrd    PATH.nrrd, attached raw little-endian data
//   tiff    PATH.tif, multi-page (BigTIFF past 3.5 GiB), one strip per page, via libtiff
//   vti     PATH.vti, VTK XML ImageData with one raw appended UInt16 array (header UInt64)
//   hdf5    PATH.h5, contiguous dataset /volume, via the HDF5 C library
//   dicom   PATH/ a directory of one CT slice per z (explicit little endian, 16 bits stored,
//           no rescale), via DCMTK
// Voxel (x, y, z) = (3x + 5y + 7z + 16·((x ^ y ^ z) & 255)) mod 65536 in every format, so the
// bricked outputs are the same volume. Prints the bytes written (all files) on stdout.
//
//   build/release/bench/gen_import_inputs --format tiff --dims 1024 1024 512 --out /var/tmp/in
#include <hdf5.h>
#include <tiffio.h>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dctk.h>
#include <dcmtk/oflog/oflog.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace {

namespace fs = std::filesystem;

uint64_t X, Y, Z;

void plane(uint64_t z, std::vector<uint16_t>& out) {
    out.resize(X * Y);
    for (uint64_t y = 0; y < Y; ++y)
        for (uint64_t x = 0; x < X; ++x)
            out[x + X * y] = uint16_t(3 * x + 5 * y + 7 * z + 16 * ((x ^ y ^ z) & 255));
}

int die(const std::string& what) {
    std::fprintf(stderr, "gen_import_inputs: %s\n", what.c_str());
    return 1;
}

// Raw planes after a text header (NRRD, and VTI with its appended-data prefix and tail).
int writeRaw(const std::string& path, const std::string& head, const std::string& tail) {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return die("cannot create " + path);
    std::fwrite(head.data(), 1, head.size(), f);
    std::vector<uint16_t> p;
    for (uint64_t z = 0; z < Z; ++z) {
        plane(z, p);
        if (std::fwrite(p.data(), 2, p.size(), f) != p.size()) return die("writing " + path);
    }
    std::fwrite(tail.data(), 1, tail.size(), f);
    if (std::fclose(f) != 0) return die("writing " + path);
    return 0;
}

int writeNrrd(const std::string& path) {
    const std::string head = "NRRD0004\ntype: uint16\ndimension: 3\nsizes: " + std::to_string(X) +
                             " " + std::to_string(Y) + " " + std::to_string(Z) +
                             "\nencoding: raw\nendian: little\n\n";
    return writeRaw(path, head, "");
}

int writeVti(const std::string& path) {
    const std::string ext = "0 " + std::to_string(X - 1) + " 0 " + std::to_string(Y - 1) + " 0 " +
                            std::to_string(Z - 1);
    std::string head =
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" "
        "byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<ImageData WholeExtent=\"" +
        ext + "\" Origin=\"0 0 0\" Spacing=\"1 1 1\">\n<Piece Extent=\"" + ext +
        "\">\n<PointData Scalars=\"density\">\n<DataArray type=\"UInt16\" Name=\"density\" "
        "format=\"appended\" offset=\"0\"/>\n</PointData>\n</Piece>\n</ImageData>\n"
        "<AppendedData encoding=\"raw\">\n_";
    const uint64_t n = X * Y * Z * 2;
    head.append(reinterpret_cast<const char*>(&n), 8);
    return writeRaw(path, head, "\n</AppendedData>\n</VTKFile>\n");
}

int writeTiff(const std::string& path) {
    const bool big = X * Y * Z * 2 > (uint64_t(7) << 29);
    TIFF* t = TIFFOpen(path.c_str(), big ? "w8" : "w");
    if (!t) return die("cannot create " + path);
    std::vector<uint16_t> p;
    for (uint64_t z = 0; z < Z; ++z) {
        TIFFSetField(t, TIFFTAG_IMAGEWIDTH, uint32_t(X));
        TIFFSetField(t, TIFFTAG_IMAGELENGTH, uint32_t(Y));
        TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, 16);
        TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, 1);
        TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT);
        TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
        TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
        TIFFSetField(t, TIFFTAG_COMPRESSION, COMPRESSION_NONE);
        TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, uint32_t(Y));
        TIFFSetField(t, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);
        TIFFSetField(t, TIFFTAG_PAGENUMBER, uint16_t(z), uint16_t(Z));
        plane(z, p);
        if (TIFFWriteEncodedStrip(t, 0, p.data(), tmsize_t(p.size() * 2)) < 0 ||
            !TIFFWriteDirectory(t)) {
            TIFFClose(t);
            return die("writing " + path);
        }
    }
    TIFFClose(t);
    return 0;
}

int writeHdf5(const std::string& path) {
    const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    if (f < 0) return die("cannot create " + path);
    const hsize_t dims[3] = {Z, Y, X};
    const hid_t space = H5Screate_simple(3, dims, nullptr);
    const hid_t d = H5Dcreate2(f, "/volume", H5T_STD_U16LE, space, H5P_DEFAULT, H5P_DEFAULT,
                               H5P_DEFAULT);
    const hsize_t one[3] = {1, Y, X};
    const hid_t mem = H5Screate_simple(3, one, nullptr);
    std::vector<uint16_t> p;
    int rc = d < 0 ? die("cannot create /volume in " + path) : 0;
    for (uint64_t z = 0; rc == 0 && z < Z; ++z) {
        plane(z, p);
        const hsize_t start[3] = {z, 0, 0};
        H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, one, nullptr);
        if (H5Dwrite(d, H5T_NATIVE_UINT16, mem, space, H5P_DEFAULT, p.data()) < 0)
            rc = die("writing " + path);
    }
    H5Sclose(mem);
    if (d >= 0) H5Dclose(d);
    H5Sclose(space);
    if (H5Fclose(f) < 0 && rc == 0) rc = die("closing " + path);
    return rc;
}

int writeDicom(const std::string& dir) {
    OFLog::configure(OFLogger::ERROR_LOG_LEVEL);
    fs::create_directories(dir);
    char uid[100];
    const std::string study = dcmGenerateUniqueIdentifier(uid, SITE_STUDY_UID_ROOT);
    const std::string series = dcmGenerateUniqueIdentifier(uid, SITE_SERIES_UID_ROOT);
    std::vector<uint16_t> p;
    for (uint64_t z = 0; z < Z; ++z) {
        DcmFileFormat ff;
        DcmDataset* ds = ff.getDataset();
        ds->putAndInsertString(DCM_SOPClassUID, UID_CTImageStorage);
        ds->putAndInsertString(DCM_SOPInstanceUID,
                               dcmGenerateUniqueIdentifier(uid, SITE_INSTANCE_UID_ROOT));
        ds->putAndInsertString(DCM_StudyInstanceUID, study.c_str());
        ds->putAndInsertString(DCM_SeriesInstanceUID, series.c_str());
        ds->putAndInsertString(DCM_Modality, "CT");
        ds->putAndInsertString(DCM_InstanceNumber, std::to_string(z + 1).c_str());
        ds->putAndInsertUint16(DCM_Rows, uint16_t(Y));
        ds->putAndInsertUint16(DCM_Columns, uint16_t(X));
        ds->putAndInsertUint16(DCM_SamplesPerPixel, 1);
        ds->putAndInsertString(DCM_PhotometricInterpretation, "MONOCHROME2");
        ds->putAndInsertUint16(DCM_BitsAllocated, 16);
        ds->putAndInsertUint16(DCM_BitsStored, 16);
        ds->putAndInsertUint16(DCM_HighBit, 15);
        ds->putAndInsertUint16(DCM_PixelRepresentation, 0);
        ds->putAndInsertString(DCM_ImagePositionPatient, ("0\\0\\" + std::to_string(z)).c_str());
        ds->putAndInsertString(DCM_ImageOrientationPatient, "1\\0\\0\\0\\1\\0");
        ds->putAndInsertString(DCM_PixelSpacing, "1\\1");
        plane(z, p);
        ds->putAndInsertUint16Array(DCM_PixelData, p.data(), p.size());
        char name[32];
        std::snprintf(name, sizeof name, "IM%06llu", static_cast<unsigned long long>(z));
        const std::string file = (fs::path(dir) / name).string();
        const OFCondition c = ff.saveFile(file.c_str(), EXS_LittleEndianExplicit);
        if (c.bad()) return die(file + ": " + c.text());
    }
    return 0;
}

uint64_t bytesOf(const std::string& path) {
    std::error_code ec;
    if (!fs::is_directory(path, ec)) return fs::file_size(path, ec);
    uint64_t n = 0;
    for (auto& e : fs::directory_iterator(path)) n += e.file_size(ec);
    return n;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Writes a procedural uint16 volume in one importable format (bench/import_bench.sh)"};
    std::string format, out;
    std::vector<uint64_t> dims;
    app.add_option("--format", format, "nrrd, tiff, vti, hdf5 or dicom")
        ->required()
        ->check(CLI::IsMember({"nrrd", "tiff", "vti", "hdf5", "dicom"}));
    app.add_option("--dims", dims, "X Y Z")->required()->expected(3);
    app.add_option("--out", out, "Output file (a directory for dicom)")->required();
    CLI11_PARSE(app, argc, argv);
    X = dims[0];
    Y = dims[1];
    Z = dims[2];
    if (X == 0 || Y == 0 || Z == 0 || X > 65535 || Y > 65535)
        return die("dims must be positive, X and Y at most 65535");
    int rc = 0;
    if (format == "nrrd") rc = writeNrrd(out);
    if (format == "tiff") rc = writeTiff(out);
    if (format == "vti") rc = writeVti(out);
    if (format == "hdf5") rc = writeHdf5(out);
    if (format == "dicom") rc = writeDicom(out);
    if (rc == 0) std::printf("%llu\n", static_cast<unsigned long long>(bytesOf(out)));
    return rc;
}
