#include "base/json_reader.h"

#include <gtest/gtest.h>

namespace vmdsm::base {
namespace {

using nlohmann::json;

TEST(JsonReader, Paths) {
    EXPECT_EQ(jsonPath("", "camera"), "camera");
    EXPECT_EQ(jsonPath("camera", "fov"), "camera.fov");
    EXPECT_EQ(jsonPath("lights", size_t(2)), "lights[2]");
    EXPECT_EQ(jsonPath(jsonPath("lights", size_t(2)), "type"), "lights[2].type");
}

TEST(JsonReader, RequiredAndOptional) {
    const json j = json::parse(R"({"camera": {"fov": 30, "eye": [1, 2, 3.5], "name": "a",
                                               "ortho": false, "samples": 3.0}})");
    auto root = JsonReader::object(j);
    ASSERT_TRUE(root.ok());
    auto cam = root->child("camera");
    ASSERT_TRUE(cam.ok()) << cam.message();
    EXPECT_EQ(cam->path(), "camera");
    EXPECT_EQ(*cam->get<double>("fov"), 30.0);
    EXPECT_EQ(*cam->get<float>("fov"), 30.0f);
    EXPECT_EQ(*cam->get<std::string>("name"), "a");
    EXPECT_EQ(*cam->get<bool>("ortho"), false);
    EXPECT_EQ(*cam->get<int>("samples"), 3);  // 3.0 is an integer
    auto eye = cam->get<std::array<double, 3>>("eye");
    ASSERT_TRUE(eye.ok());
    EXPECT_EQ((*eye)[2], 3.5);

    double up = 7;
    EXPECT_TRUE(cam->optional("up", up).ok());
    EXPECT_EQ(up, 7);  // absent: the default stays
    double fov = 0;
    EXPECT_TRUE(cam->optional("fov", fov).ok());
    EXPECT_EQ(fov, 30);
    EXPECT_TRUE(cam->has("eye"));
    EXPECT_FALSE(cam->has("target"));
}

TEST(JsonReader, ErrorsNameTheFieldPath) {
    const json j = json::parse(R"({"camera": {"fov": "wide", "eye": [1, 2], "n": 3.5, "u": -1,
                                               "big": 300}, "list": 4})");
    auto root = JsonReader::object(j);
    ASSERT_TRUE(root.ok());
    auto cam = root->child("camera");
    ASSERT_TRUE(cam.ok());
    EXPECT_EQ(cam->get<double>("fov").message(), "camera.fov: expected a number, got string");
    EXPECT_EQ(cam->get<double>("fov").code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(cam->get<double>("target").message(), "camera.target: missing");
    EXPECT_EQ((cam->get<std::array<double, 3>>("eye").message()),
              "camera.eye: expected an array of 3 values, got array");
    EXPECT_EQ(cam->get<int>("n").message(), "camera.n: expected an integer, got number");
    EXPECT_EQ(cam->get<uint32_t>("u").message(), "camera.u: -1 is outside [0, 4294967295]");
    EXPECT_EQ(cam->get<uint8_t>("big").message(), "camera.big: 300 is outside [0, 255]");
    double keep = 1;
    Status st = cam->optional("fov", keep);
    EXPECT_EQ(st.message(), "camera.fov: expected a number, got string");
    EXPECT_EQ(keep, 1);
    EXPECT_EQ(root->child("list").message(), "list: expected an object, got number");
    EXPECT_EQ(root->array("list").message(), "list: expected an array, got number");
    const json array = json::array();
    EXPECT_EQ(JsonReader::object(array).message(), "value: expected an object, got array");
}

TEST(JsonReader, ArrayElements) {
    const json j = json::parse(R"({"lights": [{"type": "point"}, {"type": 3}]})");
    auto root = JsonReader::object(j);
    ASSERT_TRUE(root.ok());
    auto lights = root->array("lights");
    ASSERT_TRUE(lights.ok());
    const json& a = **lights;
    ASSERT_EQ(a.size(), 2u);
    auto first = JsonReader::object(a[0], jsonPath(root->pathOf("lights"), size_t(0)));
    ASSERT_TRUE(first.ok());
    EXPECT_EQ(*first->get<std::string>("type"), "point");
    auto second = JsonReader::object(a[1], jsonPath(root->pathOf("lights"), size_t(1)));
    ASSERT_TRUE(second.ok());
    EXPECT_EQ(second->get<std::string>("type").message(),
              "lights[1].type: expected a string, got number");
}

TEST(JsonReader, NonFiniteNumbers) {
    json j = json::object();
    j["x"] = std::numeric_limits<double>::infinity();  // nlohmann stores it; JSON text cannot
    j["f"] = 1e300;
    auto r = JsonReader::object(j, "mip");
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->get<double>("x").message(), "mip.x: not a finite number");
    EXPECT_EQ(r->get<float>("f").message(), "mip.f: not a finite number");
    EXPECT_TRUE(r->get<double>("f").ok());
}

TEST(JsonReader, UnknownKeysAreRejected) {
    const json j = json::parse(R"({"eye": [0,0,0], "fvo": 30})");
    auto cam = JsonReader::object(j, "camera");
    ASSERT_TRUE(cam.ok());
    EXPECT_TRUE(cam->onlyKeys({"eye", "fvo"}).ok());
    Status st = cam->onlyKeys({"eye", "target", "fov"});
    EXPECT_EQ(st.message(), "camera: unknown field \"fvo\" (known: eye, target, fov)");
    const json zz = json::parse(R"({"zz": 1})");
    auto root = JsonReader::object(zz);
    ASSERT_TRUE(root.ok());
    EXPECT_EQ(root->onlyKeys({"a"}).message(), "unknown field \"zz\" (known: a)");
    const std::string longKey(60, 'k');
    const json withLongKey{{longKey, 1}};
    auto l = JsonReader::object(withLongKey);
    ASSERT_TRUE(l.ok());
    EXPECT_EQ(l->onlyKeys({"a"}).message(),
              "unknown field \"" + std::string(40, 'k') + "...\" (known: a)");
}

TEST(JsonReader, ParseJson) {
    auto ok = parseJson(R"({"a": 1})", "scene.json");
    ASSERT_TRUE(ok.ok());
    EXPECT_EQ((*ok)["a"], 1);
    auto bad = parseJson("{nope", "scene.json");
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.message().rfind("scene.json: not valid JSON: ", 0), 0u) << bad.message();
    EXPECT_EQ(bad.code(), ErrorCode::kInvalidArgument);
    // A number overflow is nlohmann's out_of_range, not a parse_error (found by fuzzing).
    auto huge = parseJson(R"({"a": 1e400})", "scene.json");
    ASSERT_FALSE(huge.ok());
    EXPECT_EQ(huge.message().rfind("scene.json: not valid JSON: ", 0), 0u) << huge.message();
}

}  // namespace
}  // namespace vmdsm::base
