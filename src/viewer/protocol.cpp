#include "viewer/protocol.h"

#include <cmath>
#include <cstring>

#include "render/transfer_function.h"

namespace vmdsm::viewer {

namespace {

std::optional<uint64_t> readSeq(const nlohmann::json& j) {
    auto it = j.find("seq");
    if (it == j.end()) return std::nullopt;
    if (it->is_number_unsigned() && it->get<uint64_t>() <= kMaxSeq) return it->get<uint64_t>();
    if (it->is_number_integer() && it->get<int64_t>() >= 0 && uint64_t(it->get<int64_t>()) <= kMaxSeq)
        return uint64_t(it->get<int64_t>());
    if (it->is_number_float()) {
        const double d = it->get<double>();
        if (std::isfinite(d) && d >= 0 && d <= double(kMaxSeq) && d == std::floor(d)) return uint64_t(d);
    }
    return std::nullopt;
}

nlohmann::json nullableInt(int64_t v) { return v < 0 ? nlohmann::json(nullptr) : nlohmann::json(v); }

}  // namespace

int jsonNestingDepth(std::string_view text) {
    int depth = 0, maxDepth = 0;
    bool inString = false, escaped = false;
    for (char c : text) {
        if (inString) {
            if (escaped) escaped = false;
            else if (c == '\\') escaped = true;
            else if (c == '"') inString = false;
            continue;
        }
        if (c == '"') inString = true;
        else if (c == '{' || c == '[') maxDepth = std::max(maxDepth, ++depth);
        else if (c == '}' || c == ']') --depth;
    }
    return maxDepth;
}

std::variant<ClientMessage, ProtocolError> parsePageMessage(bool text, std::string_view data,
                                                            const ViewLimits& limits) {
    if (!text) return ProtocolError{"binary messages are not accepted", std::nullopt};
    return parseClientMessage(data, limits);
}

std::variant<ClientMessage, ProtocolError> parseClientMessage(std::string_view text,
                                                              const ViewLimits& limits) {
    if (text.size() > kMaxMessageBytes)
        return ProtocolError{"message of " + std::to_string(text.size()) + " bytes exceeds the limit of " +
                                 std::to_string(kMaxMessageBytes),
                             std::nullopt};
    if (jsonNestingDepth(text) > kMaxJsonDepth)
        return ProtocolError{"message nests deeper than " + std::to_string(kMaxJsonDepth) + " levels",
                             std::nullopt};
    nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) return ProtocolError{"message is not valid JSON", std::nullopt};
    if (!j.is_object()) return ProtocolError{"message must be a JSON object", std::nullopt};
    const auto seq = readSeq(j);
    if (j.contains("seq") && !seq)
        return ProtocolError{"seq: expected an integer in [0, 2^53]", std::nullopt};
    auto type = j.find("type");
    if (type == j.end() || !type->is_string())
        return ProtocolError{"type: missing or not a string", seq};
    const std::string t = type->get<std::string>();
    if (!seq) return ProtocolError{"seq: missing", std::nullopt};
    if (t == "view") {
        ViewRequest r;
        r.seq = *seq;
        auto it = j.find("interacting");
        if (it == j.end() || !it->is_boolean())
            return ProtocolError{"interacting: missing or not true/false", seq};
        r.interacting = it->get<bool>();
        auto v = parseViewState(j, limits, {"type", "seq", "interacting"});
        if (!v) return ProtocolError{v.message(), seq};
        r.view = *v;
        return ClientMessage{r};
    }
    if (t == "scene") {
        SceneRequest r;
        r.seq = *seq;
        auto v = parseViewState(j, limits, {"type", "seq"});
        if (!v) return ProtocolError{v.message(), seq};
        r.view = *v;
        return ClientMessage{r};
    }
    if (t == "snapshot") {
        for (const auto& [key, value] : j.items()) {
            (void)value;
            if (key != "type" && key != "seq")
                return ProtocolError{"snapshot: unknown field \"" + key.substr(0, 40) + "\"", seq};
        }
        return ClientMessage{SnapshotRequest{*seq}};
    }
    return ProtocolError{"type: unknown message type \"" + t.substr(0, 40) + "\"", seq};
}

std::string errorMessage(std::string_view message, std::optional<uint64_t> seq) {
    nlohmann::json j{{"type", "error"}, {"message", message}};
    j["seq"] = seq ? nlohmann::json(*seq) : nlohmann::json(nullptr);
    // Replacement of invalid UTF-8 keeps a hostile field name from breaking the reply.
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

nlohmann::json colormapsJson() {
    nlohmann::json maps = nlohmann::json::array();
    for (const std::string& name : render::TransferFunction::presetNames()) {
        auto tf = render::TransferFunction::preset(name, "colormap");
        if (!tf) continue;
        nlohmann::json pts = nlohmann::json::array();
        for (const render::TfPoint& p : tf->points()) pts.push_back({p.x, p.color.x, p.color.y, p.color.z});
        maps.push_back({{"name", name}, {"points", pts}});
    }
    return maps;
}

std::string sceneMessage(uint64_t seq, const nlohmann::json& scene) {
    nlohmann::json j{{"type", "scene"}, {"seq", seq}, {"scene", scene}};
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string helloMessage(const DataInfo& info, const Histogram& h, const ViewState& defaults,
                         const ViewLimits& limits, std::string_view source) {
    nlohmann::json j{
        {"type", "hello"},
        {"protocol", 1},
        {"source", source},
        {"dataset",
         {{"name", info.name},
          {"dims", info.dims},
          {"spacing", info.spacing},
          {"valueMin", info.valueMin},
          {"valueMax", info.valueMax},
          {"voxelType", info.voxelType},
          {"timesteps", info.timesteps}}},
        {"histogram", {{"min", h.min}, {"max", h.max}, {"counts", h.counts}}},
        {"view", toJson(defaults)},
        {"colormaps", colormapsJson()},
        {"limits",
         {{"maxWidth", limits.maxWidth},
          {"maxHeight", limits.maxHeight},
          {"maxMessageBytes", kMaxMessageBytes},
          {"minFovy", kMinFovY},
          {"maxFovy", kMaxFovY},
          {"maxTfPoints", kMaxTfPoints},
          {"minDvrStep", kMinDvrStep},
          {"maxDvrStep", kMaxDvrStep}}},
    };
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

nlohmann::json frameHeader(const FrameReport& r, std::string_view type, std::string_view format) {
    return {{"type", type},         {"format", format},         {"seq", r.seq},
            {"frame", r.frame},     {"width", r.width},         {"height", r.height},
            {"fullWidth", r.fullWidth}, {"fullHeight", r.fullHeight}, {"scale", r.scale},
            {"final", r.final},     {"renderMs", r.stats.renderMs}};
}

std::string statsMessage(const FrameReport& r) {
    nlohmann::json nodes = nlohmann::json::array();
    for (const auto& n : r.stats.nodes) {
        nodes.push_back({{"name", n.name},
                         {"accesses", nullableInt(n.accesses)},
                         {"hitRate", n.hitRate ? nlohmann::json(*n.hitRate) : nlohmann::json(nullptr)},
                         {"faults", nullableInt(n.faults)},
                         {"bytesIn", nullableInt(n.bytesIn)},
                         {"busyMs", n.busyMs < 0 ? nlohmann::json(nullptr) : nlohmann::json(n.busyMs)}});
    }
    nlohmann::json j{{"type", "stats"},
                     {"seq", r.seq},
                     {"frame", r.frame},
                     {"width", r.width},
                     {"height", r.height},
                     {"scale", r.scale},
                     {"final", r.final},
                     {"renderMs", r.stats.renderMs},
                     {"encodeMs", r.encodeMs},
                     {"imageBytes", r.imageBytes},
                     {"fps", r.fps},
                     {"cancelled", r.cancelled},
                     {"rays", r.stats.rays},
                     {"shadowRays", r.stats.shadowRays},
                     {"cells", r.stats.cells},
                     {"tiles", r.stats.tiles},
                     {"nodes", nodes}};
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::vector<uint8_t> packFrame(const std::string& header, const std::vector<uint8_t>& payload) {
    std::vector<uint8_t> out(4 + header.size() + payload.size());
    const uint32_t n = uint32_t(header.size());
    out[0] = uint8_t(n);
    out[1] = uint8_t(n >> 8);
    out[2] = uint8_t(n >> 16);
    out[3] = uint8_t(n >> 24);
    std::memcpy(out.data() + 4, header.data(), header.size());
    if (!payload.empty()) std::memcpy(out.data() + 4 + header.size(), payload.data(), payload.size());
    return out;
}

}  // namespace vmdsm::viewer
