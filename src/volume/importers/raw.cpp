// Headerless raw volumes (importers.h).
#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
#include "volume/importers/voxel_stream.h"

namespace vmdsm::volume {

Result<ImportSource> importRaw(const std::string& path, const RawParams& p) {
    ImportSource s;
    s.format = "raw";
    s.headerPath = path;
    s.dataPath = path;
    s.dims = p.dims;
    s.sampleType = p.type;
    s.byteOrder = p.byteOrder;
    s.compression = p.compression.value_or(text::endsWith(path, ".gz") ? Compression::kGzip
                                                                       : Compression::kNone);
    if (s.compression == Compression::kGzip)
        s.streamSkip = p.skip;
    else
        s.fileOffset = p.skip;
    VMDSM_TRY(validateSource(s));  // which points out gzip data in a file not named .gz
    return s;
}

}  // namespace vmdsm::volume
