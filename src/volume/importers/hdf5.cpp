// HDF5 datasets through the HDF5 C library (importers.h). A 3-D dataset of 8/16/32-bit integers
// or 32/64-bit floats, contiguous or chunked with any filter the library has (gzip, shuffle,
// szip, ...), is read by hyperslabs of whole z-planes in file order, so memory is one band of
// planes plus the chunk cache whatever the dataset's size. HDF5 stores arrays in C order (the
// last dimension varies fastest), so dims [d0, d1, d2] become x = d2, y = d1, z = d0; the
// library converts the file's byte order and type to the native type on read.
//
// The library's error stack is switched off (it would print to stderr) and read back into our
// messages instead. The HDF5 library in Debian is not built thread-safe: every call here runs on
// the thread that calls the importer or reads the decoder, one at a time.
#include <fcntl.h>
#include <hdf5.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kBandBytes = uint64_t(32) << 20;   // planes read at once, contiguous data
constexpr uint64_t kMaxCache = uint64_t(64) << 20;    // chunk cache, at most

// Closes an HDF5 identifier with the right function.
class Id {
public:
    Id() = default;
    Id(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
    Id(Id&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_) {}
    Id& operator=(Id&& o) noexcept {
        std::swap(id_, o.id_);
        std::swap(close_, o.close_);
        return *this;
    }
    ~Id() {
        if (id_ >= 0 && close_) close_(id_);
    }
    hid_t get() const { return id_; }
    bool ok() const { return id_ >= 0; }

private:
    hid_t id_ = H5I_INVALID_HID;
    herr_t (*close_)(hid_t) = nullptr;
};

herr_t collect(unsigned, const H5E_error2_t* e, void* user) {
    auto* out = static_cast<std::string*>(user);
    if (e->desc && *e->desc) *out = e->desc;  // the walk goes inward: keep the innermost
    return 0;
}

// The innermost message on the library's error stack, then the stack cleared.
std::string h5Error() {
    std::string msg;
    H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collect, &msg);
    H5Eclear2(H5E_DEFAULT);
    return msg.empty() ? std::string("unknown HDF5 error") : msg;
}

void quietLibrary() {
    static const bool once = [] {
        H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
        return true;
    }();
    (void)once;
}

std::optional<SampleType> sampleTypeOf(hid_t type) {
    const H5T_class_t c = H5Tget_class(type);
    const size_t size = H5Tget_size(type);
    if (c == H5T_INTEGER) {
        const bool sign = H5Tget_sign(type) == H5T_SGN_2;
        if (size == 1) return sign ? SampleType::kInt8 : SampleType::kUint8;
        if (size == 2) return sign ? SampleType::kInt16 : SampleType::kUint16;
        if (size == 4) return sign ? SampleType::kInt32 : SampleType::kUint32;
    } else if (c == H5T_FLOAT) {
        if (size == 4) return SampleType::kFloat32;
        if (size == 8) return SampleType::kFloat64;
    }
    return std::nullopt;
}

hid_t nativeType(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return H5T_NATIVE_UINT8;
        case SampleType::kInt8: return H5T_NATIVE_INT8;
        case SampleType::kUint16: return H5T_NATIVE_UINT16;
        case SampleType::kInt16: return H5T_NATIVE_INT16;
        case SampleType::kUint32: return H5T_NATIVE_UINT32;
        case SampleType::kInt32: return H5T_NATIVE_INT32;
        case SampleType::kFloat32: return H5T_NATIVE_FLOAT;
        case SampleType::kFloat64: return H5T_NATIVE_DOUBLE;
    }
    return H5T_NATIVE_UINT8;
}

std::string className(H5T_class_t c) {
    switch (c) {
        case H5T_INTEGER: return "integer";
        case H5T_FLOAT: return "float";
        case H5T_STRING: return "string";
        case H5T_BITFIELD: return "bitfield";
        case H5T_OPAQUE: return "opaque";
        case H5T_COMPOUND: return "compound";
        case H5T_REFERENCE: return "reference";
        case H5T_ENUM: return "enum";
        case H5T_VLEN: return "variable-length";
        case H5T_ARRAY: return "array";
        default: return "unknown";
    }
}

// libhdf5 1.10 trusts the size a version 0/1 superblock's driver information block claims: it
// allocates that many bytes and reads them, the sec2 driver filling what lies past the end of
// the file with zeros, before it checks the file's length. A 123-byte file claiming 1.7 GB
// cost 5 s and 1.7 GB of memory to refuse (found by the import_hdf5 fuzz harness,
// corpus/import_hdf5/oom-driver-info-block). So the block is checked against the file first:
// the superblock is where libhdf5 looks for it (offset 0, then 512, 1024, 2048, ...), and the
// block's address is relative to the superblock's. Other versions have no such block.
Status checkDriverInfoBlock(const std::string& file) {
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail(file, ": cannot open: ", std::strerror(errno));
    struct Closer {
        int fd;
        ~Closer() { ::close(fd); }
    } closer{fd};
    struct stat st {};
    if (::fstat(fd, &st) != 0) return fail(file, ": cannot stat: ", std::strerror(errno));
    const uint64_t fileBytes = uint64_t(st.st_size);
    static constexpr unsigned char kSignature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
    auto readAt = [&](uint64_t at, unsigned char* out, size_t n) {
        return at <= fileBytes && n <= fileBytes - at && ::pread(fd, out, n, off_t(at)) == ssize_t(n);
    };
    unsigned char sb[64];
    uint64_t super = 0;
    for (;; super = super ? super * 2 : 512) {
        if (!readAt(super, sb, 8)) return {};  // no superblock: H5Fopen will say so
        if (std::memcmp(sb, kSignature, 8) == 0) break;
    }
    if (!readAt(super, sb, sizeof sb)) return {};  // too short: H5Fopen will say so
    const unsigned version = sb[8], offsetBytes = sb[13];
    if (version > 1 || (offsetBytes != 2 && offsetBytes != 4 && offsetBytes != 8)) return {};
    // After the fixed part (24 bytes, 28 in version 1): base, free-space, end-of-file and
    // driver-information addresses, each offsetBytes long, little-endian; all ones: none.
    const size_t at = (version == 0 ? 24 : 28) + 3 * offsetBytes;
    uint64_t driver = 0;
    bool undefined = true;
    for (unsigned i = 0; i < offsetBytes; ++i) {
        driver |= uint64_t(sb[at + i]) << (8 * i);
        undefined = undefined && sb[at + i] == 0xff;
    }
    if (undefined) return {};
    // The block: version, 3 reserved bytes, the information's size (4 bytes), the driver's name
    // (8 bytes), then the information.
    unsigned char head[16];
    if (driver > fileBytes || !readAt(super + driver, head, sizeof head))
        return fail(file, ": corrupt HDF5 file: the driver information block (at ", super + driver,
                    ") is past the end of the file (", fileBytes, " bytes)");
    const uint64_t info = uint64_t(head[4]) | uint64_t(head[5]) << 8 | uint64_t(head[6]) << 16 |
                          uint64_t(head[7]) << 24;
    if (info > fileBytes - (super + driver + sizeof head))
        return fail(file, ": corrupt HDF5 file: the driver information block claims ", info,
                    " bytes, past the end of the file (", fileBytes, " bytes)");
    return {};
}

struct DatasetList {
    std::vector<std::string> all, threeD;
};

// A group whose own info libhdf5 cannot read is corrupt. Checked before any of its links is
// looked up or iterated: libhdf5 1.10 reads an old-style group's local heap unchecked there, and
// a corrupt one crashed it (SEGV inside H5Ovisit, the import_hdf5 fuzz input
// corpus/import_hdf5/crash-corrupt-group-heap), where H5Gget_info fails cleanly on that file.
// Not every corruption is found this way: libhdf5 itself does not validate what it reads.
Status checkGroup(hid_t loc, const char* path, const std::string& file) {
    H5G_info_t gi;
    if (H5Gget_info_by_name(loc, path, &gi, H5P_DEFAULT) < 0)
        return fail(file, ": corrupt HDF5 file: cannot read group ", path, ": ", h5Error());
    return {};
}

struct Walk {
    DatasetList* list;
    std::vector<haddr_t> seen;  // groups visited (hard links can make cycles)
    int depth = 0;
    bool stop = false;
};

herr_t walkLink(hid_t group, const char* name, const H5L_info_t* link, void* user);

// Lists the datasets under `group` (at `prefix`, "" for the root), depth first in name order,
// as H5Ovisit did, but checking every group before its links are read (checkGroup).
void walkGroup(hid_t group, const std::string& prefix, Walk& w) {
    H5G_info_t gi;
    if (H5Gget_info(group, &gi) < 0 || w.depth > 64) return;  // corrupt or absurd: not listed
    ++w.depth;
    std::pair<Walk*, const std::string*> ctx{&w, &prefix};
    hsize_t idx = 0;
    H5Literate(group, H5_INDEX_NAME, H5_ITER_NATIVE, &idx, walkLink, &ctx);
    --w.depth;
}

herr_t walkLink(hid_t group, const char* name, const H5L_info_t* link, void* user) {
    auto& [w, prefix] = *static_cast<std::pair<Walk*, const std::string*>*>(user);
    if (link->type != H5L_TYPE_HARD) return 0;  // soft and external links are not followed
    H5O_info_t info;
    if (H5Oget_info_by_name2(group, name, &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) return 0;
    const std::string n = *prefix + "/" + name;
    if (info.type == H5O_TYPE_GROUP) {
        if (std::find(w->seen.begin(), w->seen.end(), info.addr) != w->seen.end()) return 0;
        w->seen.push_back(info.addr);
        Id g(H5Gopen2(group, name, H5P_DEFAULT), H5Gclose);
        if (g.ok()) walkGroup(g.get(), n, *w);
        return w->stop ? 1 : 0;
    }
    if (info.type != H5O_TYPE_DATASET) return 0;
    w->list->all.push_back(n);
    Id d(H5Dopen2(group, name, H5P_DEFAULT), H5Dclose);
    if (d.ok()) {
        Id sp(H5Dget_space(d.get()), H5Sclose);
        if (sp.ok() && H5Sget_simple_extent_ndims(sp.get()) == 3) w->list->threeD.push_back(n);
    }
    w->stop = w->list->all.size() >= 1000;  // enough to list
    return w->stop ? 1 : 0;
}

DatasetList listDatasets(hid_t file) {
    DatasetList l;
    Walk w{&l, {}, 0, false};
    walkGroup(file, "", w);
    H5Eclear2(H5E_DEFAULT);
    return l;
}

std::string joined(const std::vector<std::string>& v) {
    std::string s;
    for (size_t i = 0; i < v.size() && i < 12; ++i) s += (i ? ", " : "") + v[i];
    if (v.size() > 12) s += ", ...";
    return s.empty() ? std::string("none") : s;
}

// What the decoder needs; shared by every decoder the source opens.
struct Hdf5Plan {
    std::string file, dataset;
    Dims3 dims{};  // x, y, z
    SampleType type = SampleType::kUint8;
    uint64_t bandPlanes = 1;
    uint64_t cacheBytes = 0;
    uint64_t storageBytes = 0;
};

// Reads the dataset band by band: hyperslab [z, z + bandPlanes) × all y × all x.
class Hdf5Decoder final : public ByteSource {
public:
    explicit Hdf5Decoder(Hdf5Plan p) : p_(std::move(p)) {}

    Status open() {
        quietLibrary();
        file_ = Id(H5Fopen(p_.file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
        if (!file_.ok()) return fail(p_.file, ": cannot open as HDF5: ", h5Error());
        Id dapl(H5Pcreate(H5P_DATASET_ACCESS), H5Pclose);
        // Chunks that span several bands stay cached between bands; 521 slots (a prime, as
        // the library advises) and w0 = 1: evict fully read chunks first.
        H5Pset_chunk_cache(dapl.get(), 521, size_t(p_.cacheBytes), 1.0);
        dset_ = Id(H5Dopen2(file_.get(), p_.dataset.c_str(), dapl.get()), H5Dclose);
        if (!dset_.ok())
            return fail(p_.file, ": cannot open dataset ", p_.dataset, ": ", h5Error());
        space_ = Id(H5Dget_space(dset_.get()), H5Sclose);
        if (!space_.ok()) return fail(p_.file, ": dataset ", p_.dataset, ": ", h5Error());
        hsize_t d[3] = {0, 0, 0};
        if (H5Sget_simple_extent_ndims(space_.get()) != 3 ||
            H5Sget_simple_extent_dims(space_.get(), d, nullptr) != 3 || d[2] != p_.dims[0] ||
            d[1] != p_.dims[1] || d[0] != p_.dims[2])
            return fail(p_.file, ": dataset ", p_.dataset, " changed since it was imported");
        return {};
    }

    Result<uint64_t> readSome(void* dst, uint64_t n) override {
        if (pos_ == band_.size()) {
            if (nextZ_ == p_.dims[2]) return uint64_t(0);
            VMDSM_TRY(readBand());
        }
        const uint64_t k = std::min<uint64_t>(n, band_.size() - pos_);
        std::memcpy(dst, band_.data() + pos_, k);
        pos_ += k;
        return k;
    }
    uint64_t inputBytes() const override {
        return p_.dims[2] ? uint64_t(double(p_.storageBytes) * double(nextZ_) / double(p_.dims[2]))
                          : 0;
    }

private:
    Status readBand() {
        const uint64_t planes = std::min(p_.bandPlanes, p_.dims[2] - nextZ_);
        const uint64_t planeBytes = p_.dims[0] * p_.dims[1] * sampleSize(p_.type);
        band_.resize(planes * planeBytes);
        const hsize_t start[3] = {hsize_t(nextZ_), 0, 0};
        const hsize_t count[3] = {hsize_t(planes), hsize_t(p_.dims[1]), hsize_t(p_.dims[0])};
        if (H5Sselect_hyperslab(space_.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0)
            return fail(p_.file, ": dataset ", p_.dataset, ": cannot select planes ", nextZ_, ": ",
                        h5Error());
        Id mem(H5Screate_simple(3, count, nullptr), H5Sclose);
        if (H5Dread(dset_.get(), nativeType(p_.type), mem.get(), space_.get(), H5P_DEFAULT,
                    band_.data()) < 0)
            return fail(p_.file, ": dataset ", p_.dataset, ": cannot read z-planes ", nextZ_,
                        "..", nextZ_ + planes - 1, " (corrupt or truncated file?): ", h5Error());
        nextZ_ += planes;
        pos_ = 0;
        return {};
    }

    Hdf5Plan p_;
    Id file_, dset_, space_;
    std::vector<uint8_t> band_;
    uint64_t pos_ = 0, nextZ_ = 0;
};

}  // namespace

Result<ImportSource> importHdf5(const std::string& pathArg, const std::string& datasetArg) {
    quietLibrary();
    // "file.h5:/group/dataset": the dataset after the last ':' that is followed by '/' and
    // leaves an existing file before it.
    std::string file = pathArg, dataset = datasetArg;
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) {
        for (size_t at = pathArg.rfind(":/"); at != std::string::npos && at > 0;
             at = pathArg.rfind(":/", at - 1)) {
            if (std::filesystem::exists(pathArg.substr(0, at), ec)) {
                file = pathArg.substr(0, at);
                if (!dataset.empty() && dataset != pathArg.substr(at + 1))
                    return fail(pathArg, ": names dataset ", pathArg.substr(at + 1),
                                " but --array says ", dataset);
                dataset = pathArg.substr(at + 1);
                break;
            }
            if (at == 0) break;
        }
        if (!std::filesystem::exists(file, ec)) return fail(file, ": no such file");
    }
    if (H5Fis_hdf5(file.c_str()) <= 0) {
        H5Eclear2(H5E_DEFAULT);
        return fail(file, ": not an HDF5 file (no HDF5 signature)");
    }
    VMDSM_TRY(checkDriverInfoBlock(file));
    Id f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!f.ok()) return fail(file, ": cannot open as HDF5: ", h5Error());
    VMDSM_TRY(checkGroup(f.get(), "/", file));

    if (dataset.empty()) {
        const DatasetList l = listDatasets(f.get());
        if (l.threeD.size() != 1)
            return fail(file, ": which dataset? name one as ", file, ":/path or with --array; the "
                              "file's 3-D datasets: ", joined(l.threeD),
                        l.all.size() > l.threeD.size() ? "; all datasets: " + joined(l.all) : "");
        dataset = l.threeD[0];
    }
    if (dataset[0] != '/') dataset = "/" + dataset;
    // Walk the path so that a missing group or dataset is named as such.
    for (size_t at = 1; at <= dataset.size(); ++at) {
        if (at != dataset.size() && dataset[at] != '/') continue;
        const std::string prefix = dataset.substr(0, at);
        // Its group is checked before the link is looked up in it (checkGroup); the root was.
        if (const size_t slash = prefix.rfind('/'); slash > 0)
            VMDSM_TRY(checkGroup(f.get(), prefix.substr(0, slash).c_str(), file));
        const htri_t e = H5Lexists(f.get(), prefix.c_str(), H5P_DEFAULT);
        if (e <= 0) {
            H5Eclear2(H5E_DEFAULT);
            return fail(file, ": no ", at == dataset.size() ? "dataset " : "group ", prefix,
                        " (the file's datasets: ", joined(listDatasets(f.get()).all), ")");
        }
    }
    H5O_info_t info;
    if (H5Oget_info_by_name2(f.get(), dataset.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0)
        return fail(file, ": ", dataset, ": ", h5Error());
    if (info.type != H5O_TYPE_DATASET)
        return fail(file, ": ", dataset, " is a ", info.type == H5O_TYPE_GROUP ? "group" : "named type",
                    ", not a dataset (the file's datasets: ", joined(listDatasets(f.get()).all), ")");
    Id d(H5Dopen2(f.get(), dataset.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.ok()) return fail(file, ": cannot open dataset ", dataset, ": ", h5Error());
    Id space(H5Dget_space(d.get()), H5Sclose);
    const int nd = H5Sget_simple_extent_ndims(space.get());
    hsize_t dims[H5S_MAX_RANK] = {};
    if (nd > 0) H5Sget_simple_extent_dims(space.get(), dims, nullptr);
    if (nd != 3) {
        std::string shape;
        for (int i = 0; i < nd; ++i) shape += (i ? " x " : "") + std::to_string(dims[i]);
        return fail(file, ": dataset ", dataset, " has ", nd < 0 ? 0 : nd, " dimensions",
                    shape.empty() ? "" : " (" + shape + ")", "; a volume needs 3");
    }
    Id type(H5Dget_type(d.get()), H5Tclose);
    auto st = sampleTypeOf(type.get());
    if (!st)
        return fail(file, ": dataset ", dataset, " holds ", H5Tget_size(type.get()), "-byte ",
                    className(H5Tget_class(type.get())),
                    " values; supported: 8/16/32-bit integers, 32/64-bit floats");

    ImportSource s;
    s.format = "hdf5";
    s.headerPath = pathArg;
    s.dataPath = file;
    s.dims = {uint64_t(dims[2]), uint64_t(dims[1]), uint64_t(dims[0])};
    s.sampleType = *st;
    s.byteOrder = std::endian::native == std::endian::little ? ByteOrder::kLittle : ByteOrder::kBig;

    Hdf5Plan p;
    p.file = file;
    p.dataset = dataset;
    p.dims = s.dims;
    p.type = *st;
    p.storageBytes = H5Dget_storage_size(d.get());
    const uint64_t planeBytes = s.dims[0] * s.dims[1] * sampleSize(*st);
    Id dcpl(H5Dget_create_plist(d.get()), H5Pclose);
    std::string layout = "contiguous";
    p.bandPlanes = std::clamp<uint64_t>(kBandBytes / std::max<uint64_t>(planeBytes, 1), 1, s.dims[2]);
    p.cacheBytes = uint64_t(1) << 20;
    if (H5Pget_layout(dcpl.get()) == H5D_CHUNKED) {
        hsize_t c[3] = {1, 1, 1};
        H5Pget_chunk(dcpl.get(), 3, c);
        const uint64_t chunkBytes = uint64_t(c[0]) * c[1] * c[2] * sampleSize(*st);
        const uint64_t rowChunks = ((s.dims[0] + c[2] - 1) / c[2]) * ((s.dims[1] + c[1] - 1) / c[1]);
        // Bands of whole chunk rows read every chunk once; if a chunk row is too deep for
        // that, read fewer planes and cache one row of chunks (else chunks are decoded again
        // for every band).
        if (uint64_t(c[0]) * planeBytes <= 2 * kBandBytes) {
            p.bandPlanes = std::min<uint64_t>(c[0], s.dims[2]);
            p.cacheBytes = std::min(chunkBytes, kMaxCache);
        } else {
            p.cacheBytes = std::min(rowChunks * chunkBytes, kMaxCache);
            if (rowChunks * chunkBytes > kMaxCache)
                s.notes.push_back("chunks " + std::to_string(c[0]) + " planes deep do not fit the "
                                  "chunk cache: they are decompressed once per band (slow)");
        }
        layout = "chunked " + std::to_string(c[2]) + "x" + std::to_string(c[1]) + "x" +
                 std::to_string(c[0]);
        const int nf = H5Pget_nfilters(dcpl.get());
        for (int i = 0; i < nf; ++i) {
            unsigned flags = 0;
            size_t nelem = 0;
            char name[64] = {};
            const H5Z_filter_t id =
                H5Pget_filter2(dcpl.get(), unsigned(i), &flags, &nelem, nullptr, sizeof name, name, nullptr);
            if (H5Zfilter_avail(id) <= 0) {
                H5Eclear2(H5E_DEFAULT);
                return fail(file, ": dataset ", dataset, " uses filter ", int(id), " ('", name,
                            "'), which this HDF5 library does not have");
            }
            layout += std::string(", ") + (id == H5Z_FILTER_DEFLATE ? "gzip" : name);
        }
    }
    s.decoderBytes = p.bandPlanes * planeBytes + p.cacheBytes + (uint64_t(8) << 20);
    s.codec = "HDF5 " + dataset + ", " + layout;
    s.notes.push_back("dataset " + dataset + " (" + layout + "); HDF5 dims [" +
                      std::to_string(dims[0]) + ", " + std::to_string(dims[1]) + ", " +
                      std::to_string(dims[2]) + "] in C order are z, y, x");
    s.notes.push_back("spacing 1 1 1 unless --spacing (HDF5 has no standard spacing attribute)");
    s.decoder = [p]() -> Result<std::unique_ptr<ByteSource>> {
        auto dec = std::make_unique<Hdf5Decoder>(p);
        VMDSM_TRY(dec->open());
        return std::unique_ptr<ByteSource>(std::move(dec));
    };
    VMDSM_TRY(validateSource(s));
    return s;
}

}  // namespace vmdsm::volume
