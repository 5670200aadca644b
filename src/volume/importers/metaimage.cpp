// MetaImage (ITK MetaIO): .mhd with a separate ElementDataFile, .mha with ElementDataFile = LOCAL
// (importers.h). Reference: itk.org/Wiki/ITK/MetaIO/Documentation. TransformMatrix and Offset
// (with ElementSpacing) become the index-to-world transform in LPS, as ITK reads them.
#include <sys/stat.h>

#include <array>
#include <cmath>
#include <map>
#include <string_view>
#include <utility>
#include <vector>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
#include "volume/importers/voxel_stream.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kMaxHeader = uint64_t(1) << 20;

Result<SampleType> metaType(const std::string& path, const std::string& v) {
    static const std::map<std::string, SampleType> kTypes = {
        {"MET_UCHAR", SampleType::kUint8},  {"MET_CHAR", SampleType::kInt8},
        {"MET_USHORT", SampleType::kUint16}, {"MET_SHORT", SampleType::kInt16},
        {"MET_UINT", SampleType::kUint32},   {"MET_INT", SampleType::kInt32},
        {"MET_ULONG", SampleType::kUint32},  {"MET_LONG", SampleType::kInt32},  // 4 bytes in MetaIO
        {"MET_FLOAT", SampleType::kFloat32}, {"MET_DOUBLE", SampleType::kFloat64},
    };
    auto it = kTypes.find(v);
    if (it != kTypes.end()) return it->second;
    return fail(path, ": MetaImage ElementType '", v,
                "' is not supported (supported: MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, "
                "MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE; one channel)");
}

Result<bool> metaBool(const std::string& path, const std::string& key, const std::string& v) {
    const std::string l = text::lower(v);
    if (l == "true" || l == "1" || l == "yes") return true;
    if (l == "false" || l == "0" || l == "no") return false;
    return fail(path, ": MetaImage field ", key, " = '", v, "' is not True or False");
}

// TransformMatrix (or Rotation/Orientation): nine numbers, the direction of axis i, then of j,
// then of k (as ITK's MetaImageIO reads them); Offset (or Position/Origin): the world position of
// voxel (0, 0, 0). World = Offset + Σ index·spacing·direction, in LPS (ITK's convention, which
// MetaImage files follow). AnatomicalOrientation and CenterOfRotation do not change where the
// voxels are (ITK ignores both for images); a non-zero CenterOfRotation is noted.
Status metaOrientation(const std::string& path, std::map<std::string, std::string>& f,
                       ImportSource& s) {
    // Keys are stored lower-case; messages use the names as MetaIO spells them.
    using Key = std::pair<const char*, const char*>;
    auto field = [&](std::initializer_list<Key> keys, const char** name) -> std::string* {
        for (const auto& [k, spelled] : keys)
            if (auto it = f.find(k); it != f.end()) {
                *name = spelled;
                return &it->second;
            }
        return nullptr;
    };
    const char* tmName = nullptr;
    const char* offName = nullptr;
    const std::string* tm = field({{"transformmatrix", "TransformMatrix"},
                                   {"rotation", "Rotation"},
                                   {"orientation", "Orientation"}},
                                  &tmName);
    const std::string* off =
        field({{"offset", "Offset"}, {"position", "Position"}, {"origin", "Origin"}}, &offName);
    if (!tm && !off) return {};
    auto numbers = [&](const std::string& v, const char* key,
                       size_t n) -> Result<std::vector<double>> {
        const auto parts = text::splitWhitespace(v);
        if (parts.size() != n)
            return fail(path, ": MetaImage ", key, " has ", parts.size(), " values, expected ", n);
        std::vector<double> out;
        for (auto p : parts) {
            auto d = text::parseDouble(p);
            if (!d) return fail(path, ": MetaImage ", key, ": ", d.message());
            out.push_back(*d);
        }
        return out;
    };
    std::array<std::array<double, 3>, 3> cols{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    if (tm) {
        auto m = numbers(*tm, tmName, 9);
        if (!m) return m.error();
        for (size_t a = 0; a < 3; ++a)
            for (size_t r = 0; r < 3; ++r) cols[a][r] = (*m)[3 * a + r];
    }
    for (size_t a = 0; a < 3; ++a) {
        if (!(s.spacing[a] > 0))
            return fail(path, ": MetaImage ElementSpacing[", a, "] = ", s.spacing[a],
                        ": zero spacing");
        for (size_t r = 0; r < 3; ++r) cols[a][r] *= s.spacing[a];
    }
    std::array<double, 3> origin{0, 0, 0};
    if (off) {
        auto o = numbers(*off, offName, 3);
        if (!o) return o.error();
        origin = {(*o)[0], (*o)[1], (*o)[2]};
    }
    const WorldTransform t = WorldTransform::fromColumns(cols, origin, "LPS");
    VMDSM_TRY(t.check(path + ": MetaImage " + (tm ? std::string(tmName) : "") +
                      (tm && off ? "/" : "") + (off ? offName : "")));
    s.indexToWorld = t;
    s.spacing = t.spacing();
    std::string note = "orientation from the MetaImage TransformMatrix and Offset (LPS, as ITK)";
    if (auto it = f.find("anatomicalorientation"); it != f.end())
        note += "; AnatomicalOrientation " + it->second + " not used (as ITK)";
    s.notes.push_back(note);
    if (auto it = f.find("centerofrotation"); it != f.end()) {
        auto c = numbers(it->second, "CenterOfRotation", 3);
        if (c && ((*c)[0] != 0 || (*c)[1] != 0 || (*c)[2] != 0))
            s.notes.push_back("MetaImage CenterOfRotation " + it->second +
                              " does not move an image's voxels (not used, as ITK)");
    }
    return {};
}

}  // namespace

Result<ImportSource> importMetaImage(const std::string& path) {
    auto head = text::readFilePrefix(path, kMaxHeader);
    if (!head) return head.error();
    const std::string& h = *head;
    std::map<std::string, std::string> f;  // lower-case key -> value
    uint64_t pos = 0, dataStart = 0;
    bool sawDataFile = false;
    while (auto line = text::lineAt(h, pos)) {
        pos = line->next;
        std::string_view t = text::trim(line->text);
        if (t.empty() || t.front() == '#') continue;
        const size_t eq = t.find('=');
        if (eq == std::string_view::npos) {
            if (f.empty())
                return fail(path, ": not a MetaImage header (first line '", t.substr(0, 40),
                            "' has no 'Key = Value')");
            return fail(path, ": malformed MetaImage header line '", t.substr(0, 80), "'");
        }
        const std::string key = text::lower(text::trim(t.substr(0, eq)));
        f[key] = std::string(text::trim(t.substr(eq + 1)));
        if (key == "elementdatafile") {  // always the last field; data may follow at once
            sawDataFile = true;
            dataStart = line->next;
            if (!line->terminated && f[key] == "LOCAL")
                return fail(path, ": truncated: no data after 'ElementDataFile = LOCAL'");
            break;
        }
    }
    if (f.empty() || (!f.count("ndims") && !f.count("objecttype")))
        return fail(path, ": not a MetaImage header (no NDims or ObjectType field)");
    if (!sawDataFile) return fail(path, ": MetaImage field ElementDataFile is missing");

    ImportSource s;
    s.format = "metaimage";
    s.headerPath = path;
    if (f.count("objecttype") && text::lower(f["objecttype"]) != "image")
        return fail(path, ": MetaImage ObjectType '", f["objecttype"], "' is not Image");
    for (const char* req : {"ndims", "dimsize", "elementtype"})
        if (!f.count(req)) return fail(path, ": MetaImage field '", req, "' is missing");
    auto nd = text::parseUint(f["ndims"]);
    if (!nd) return fail(path, ": MetaImage NDims: ", nd.message());
    if (*nd != 3) return fail(path, ": MetaImage NDims = ", *nd, " is not supported (only 3)");
    auto ds = text::splitWhitespace(f["dimsize"]);
    if (ds.size() != 3) return fail(path, ": MetaImage DimSize needs 3 values");
    for (int a = 0; a < 3; ++a) {
        auto v = text::parseUint(ds[a]);
        if (!v) return fail(path, ": MetaImage DimSize: ", v.message());
        s.dims[a] = *v;
    }
    if (f.count("elementnumberofchannels") && f["elementnumberofchannels"] != "1")
        return fail(path, ": MetaImage ElementNumberOfChannels = ", f["elementnumberofchannels"],
                    " is not supported (only scalar volumes)");
    auto type = metaType(path, f["elementtype"]);
    if (!type) return type.error();
    s.sampleType = *type;
    for (const char* key : {"elementspacing", "elementsize"}) {
        if (!f.count(key)) continue;
        const char* spelled =
            std::string_view(key) == "elementspacing" ? "ElementSpacing" : "ElementSize";
        auto v = text::splitWhitespace(f[key]);
        if (v.size() != 3) return fail(path, ": MetaImage ", key, " needs 3 values");
        for (int a = 0; a < 3; ++a) {
            auto d = text::parseDouble(v[a]);
            if (!d) return fail(path, ": MetaImage ", key, ": ", d.message());
            const bool oriented = f.count("transformmatrix") || f.count("rotation") ||
                                  f.count("orientation") || f.count("offset") ||
                                  f.count("position") || f.count("origin");
            if (oriented && !(*d > 0))
                return fail(path, ": MetaImage ", spelled, " value ", a + 1, " = ", v[a],
                            ": zero or negative spacing (with a TransformMatrix/Offset)");
            s.spacing[a] = std::fabs(*d);
        }
        break;  // ElementSpacing wins over ElementSize
    }
    for (const char* key : {"binarydatabyteordermsb", "elementbyteordermsb", "byteordermsb"}) {
        if (!f.count(key)) continue;
        auto b = metaBool(path, key, f[key]);
        if (!b) return b.error();
        s.byteOrder = *b ? ByteOrder::kBig : ByteOrder::kLittle;
        break;
    }
    if (f.count("binarydata")) {
        auto b = metaBool(path, "BinaryData", f["binarydata"]);
        if (!b) return b.error();
        s.encoding = *b ? Encoding::kBinary : Encoding::kAscii;
    }
    if (f.count("compresseddata")) {
        auto b = metaBool(path, "CompressedData", f["compresseddata"]);
        if (!b) return b.error();
        if (*b) s.compression = Compression::kGzip;
    }
    if (s.compression == Compression::kGzip && s.encoding == Encoding::kAscii)
        return fail(path, ": MetaImage CompressedData with BinaryData = False is not supported");
    int64_t headerSize = 0;
    if (f.count("headersize")) {
        auto v = text::parseInt(f["headersize"]);
        if (!v || *v < -1) return fail(path, ": MetaImage HeaderSize '", f["headersize"], "'");
        headerSize = *v;
    }

    const std::string& df = f["elementdatafile"];
    uint64_t base = 0;
    if (df == "LOCAL" || df == "Local" || df == "local") {
        s.dataPath = path;
        base = dataStart;
    } else if (df == "LIST" || text::startsWith(df, "LIST ") || df.find('%') != std::string::npos ||
               text::splitWhitespace(df).size() != 1) {
        return fail(path, ": MetaImage ElementDataFile = '", df,
                    "' names several files; only one data file (or LOCAL) is supported");
    } else {
        s.dataPath = text::resolveBeside(path, df);
    }
    if (headerSize == -1) {
        if (s.compression != Compression::kNone || s.encoding != Encoding::kBinary)
            return fail(path, ": MetaImage HeaderSize = -1 needs uncompressed binary data");
        struct stat st {};
        if (::stat(s.dataPath.c_str(), &st) != 0)
            return fail(s.dataPath, ": cannot open the data file");
        auto bytes = checkedVolumeBytes(s.dims, sampleSize(s.sampleType));
        if (!bytes) return fail(path, ": ", bytes.message());
        if (uint64_t(st.st_size) < base + *bytes)
            return fail(s.dataPath, ": truncated: ", *bytes, " bytes of data are needed but it "
                        "has only ", st.st_size);
        s.fileOffset = uint64_t(st.st_size) - *bytes;
    } else {
        s.fileOffset = base + uint64_t(headerSize);
    }
    VMDSM_TRY(validateSource(s));
    VMDSM_TRY(metaOrientation(path, f, s));
    return s;
}

}  // namespace vmdsm::volume
