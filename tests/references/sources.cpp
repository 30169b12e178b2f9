// The reference sources on hand-made scenes: LiDAR's range cut, noise and dropout; radar and map
// boxes against hand computations; culling; Combined's order and kinds; invalid input.
#include <doctest/doctest.h>

#include <r4d/graph/inputs.hpp>
#include <r4d/graph/graph.hpp>
#include <r4d/references/references.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

using namespace r4d;

namespace {

constexpr double not_a_number = std::numeric_limits<double>::quiet_NaN();
constexpr double f = 500, cx = 320, cy = 96;  // a 640 x 192 pinhole camera

SceneRecord scene() {
    SceneRecord s;
    s.id = "hand";
    s.camera = Camera::pinhole(f, f, cx, cy);
    s.width = 640;
    s.height = 192;
    return s;
}

Object3D object(std::string type, double z, Box2D box = Box2D(100, 80, 140, 110)) {
    Object3D o;
    o.type = std::move(type);
    o.box = box;
    o.height = 1.5, o.width = 1.7, o.length = 4.0;
    o.location = {1.0, 1.6, z};
    return o;
}

RadarMeasurement radar_return(double range, double azimuth, double rcs = 10) {
    return RadarMeasurement{range, azimuth, 0.15, 0.017, rcs, std::nullopt};
}

// Every reference as graph::validate needs it, checked through the graph's own rule.
void check_valid(const SceneRecord& s, const std::vector<Reference>& refs) {
    Frame frame;
    frame.id = s.id;
    frame.width = s.width, frame.height = s.height;
    frame.references = refs;
    CHECK_NOTHROW(graph::validate(frame));
}

}  // namespace

TEST_CASE("LiDAR keeps detections of its classes at 0 < z < range") {
    SceneRecord s = scene();
    s.detections = {object("Car", 10), object("Van", 39.9), object("Car", 40), object("Truck", 60),
                    object("Car", -5), object("Pedestrian", 12), object("DontCare", 15)};
    s.detections[1].score = 0.7;
    Rng rng(1);
    const auto refs = LidarSource().references(s, rng);
    REQUIRE(refs.size() == 2);
    CHECK(refs[0].distance == 10);
    CHECK(refs[0].type == "Car");
    CHECK(refs[0].kind == ReferenceKind::lidar);
    CHECK(refs[0].confidence == 1.0);
    CHECK(refs[0].box == Box2D(100, 80, 140, 110));
    CHECK(refs[1].distance == 39.9);
    CHECK(refs[1].confidence == 0.7);

    // An 80 m LiDAR sees the 40 m and 60 m vehicles too; an empty class list takes every class
    // except DontCare.
    LidarOptions all;
    all.range = 80;
    all.classes = {};
    const auto more = LidarSource(all).references(s, rng);
    CHECK(more.size() == 5);
    for (const auto& r : more) CHECK(r.type != "DontCare");
}

TEST_CASE("LiDAR distance noise has the configured sigma and is reproducible") {
    SceneRecord s = scene();
    s.detections.assign(4000, object("Car", 20));
    LidarOptions o;
    o.noise_absolute = 0.5;
    o.noise_relative = 0.01;  // sigma = 0.5 + 0.01 * 20 = 0.7 m
    const LidarSource lidar(o);
    Rng rng(42);
    const auto refs = lidar.references(s, rng);
    REQUIRE(refs.size() == 4000);
    double sum = 0, sum2 = 0;
    for (const auto& r : refs) sum += r.distance, sum2 += r.distance * r.distance;
    const double mean = sum / 4000, sd = std::sqrt(sum2 / 4000 - mean * mean);
    CHECK(std::abs(mean - 20) < 4 * 0.7 / std::sqrt(4000.0));
    CHECK(sd == doctest::Approx(0.7).epsilon(0.05));

    Rng same(42), other(43);
    const auto again = lidar.references(s, same);
    const auto different = lidar.references(s, other);
    CHECK(again[17].distance == refs[17].distance);
    CHECK(different[17].distance != refs[17].distance);
}

TEST_CASE("LiDAR dropout misses the configured share") {
    SceneRecord s = scene();
    s.detections.assign(5000, object("Car", 25));
    LidarOptions o;
    o.dropout = 0.3;
    Rng rng(7);
    const double kept = double(LidarSource(o).references(s, rng).size()) / 5000;
    CHECK(kept == doctest::Approx(0.7).epsilon(0.03));
    o.dropout = 1;
    CHECK(LidarSource(o).references(s, rng).empty());
}

TEST_CASE("LiDAR clips boxes to the image, drops those outside and those too small") {
    SceneRecord s = scene();
    s.detections = {object("Car", 10, Box2D(600, 150, 700, 250)),   // partly outside: clipped
                    object("Car", 11, Box2D(650, 10, 700, 40)),     // right of the image
                    object("Car", 12, Box2D(50, 50, 80, 55)),       // 5 px high
                    object("Car", 13, Box2D(50, 50, 80, 50))};      // zero area
    Rng rng(1);
    const auto refs = LidarSource().references(s, rng);
    REQUIRE(refs.size() == 2);
    CHECK(refs[0].box == Box2D(600, 150, 640, 192));
    CHECK(refs[1].distance == 12);
    check_valid(s, refs);
    LidarOptions tall;
    tall.min_box_height = 10;
    CHECK(LidarSource(tall).references(s, rng).size() == 1);
}

TEST_CASE("LiDAR rejects invalid input") {
    SceneRecord s = scene();
    Rng rng(1);
    s.detections = {object("Car", 10)};
    s.detections[0].location.x() = not_a_number;
    CHECK_THROWS_AS(LidarSource().references(s, rng), Error);
    s.detections = {object("Car", 10)};
    s.detections[0].score = 1.5;
    CHECK_THROWS_WITH_AS(LidarSource().references(s, rng), doctest::Contains("outside [0, 1]"), Error);
    s.detections = {object("Car", 10)};
    s.width = 0;
    CHECK_THROWS_WITH_AS(LidarSource().references(s, rng), doctest::Contains("image size"), Error);
    LidarOptions bad;
    bad.dropout = -0.1;
    CHECK_THROWS_AS(LidarSource{bad}, Error);
    bad = {};
    bad.range = not_a_number;
    CHECK_THROWS_AS(LidarSource{bad}, Error);
}

TEST_CASE("radar boxes come from the size prior on a flat ground, by hand") {
    SceneRecord s = scene();
    const double r = 50, a = 0.1;
    s.radar = {radar_return(r, a), radar_return(150, -0.02, 20)};
    Rng rng(1);
    const auto refs = RadarSource().references(s, rng);
    REQUIRE(refs.size() == 2);
    const double x = r * std::sin(a), z = r * std::cos(a);
    const Reference& ref = refs[0];
    CHECK(ref.kind == ReferenceKind::radar);
    CHECK(ref.distance == doctest::Approx(z).epsilon(1e-12));
    CHECK(ref.box.x1() == doctest::Approx(cx + f * (x - 0.9) / z).epsilon(1e-12));
    CHECK(ref.box.x2() == doctest::Approx(cx + f * (x + 0.9) / z).epsilon(1e-12));
    CHECK(ref.box.y1() == doctest::Approx(cy + f * (1.65 - 1.5) / z).epsilon(1e-12));
    CHECK(ref.box.y2() == doctest::Approx(cy + f * 1.65 / z).epsilon(1e-12));
    const double confidence = 1 / (1 + std::exp(-(10.0 - 5) / 3)) / (1 + 0.15 / 1.0);
    CHECK(ref.confidence == doctest::Approx(confidence).epsilon(1e-12));
    // Far beyond LiDAR range, and a stronger return counts more.
    CHECK(refs[1].distance > 140);
    CHECK(refs[1].confidence > refs[0].confidence);
}

TEST_CASE("radar boxes use all of P2, translation included") {
    SceneRecord s = scene();
    Projection P;  // KITTI's P2 of frame 000000
    P << 707.0493, 0, 604.0814, 45.75831, 0, 707.0493, 180.5066, -0.3454157, 0, 0, 1, 0.004981016;
    s.camera = Camera(P);
    s.width = 1242, s.height = 375;
    s.radar = {radar_return(30, 0)};
    Rng rng(1);
    const auto refs = RadarSource().references(s, rng);
    REQUIRE(refs.size() == 1);
    const double z = 30, w = z + P(2, 3);
    CHECK(refs[0].box.x1() == doctest::Approx((P(0, 0) * -0.9 + P(0, 2) * z + P(0, 3)) / w).epsilon(1e-12));
    CHECK(refs[0].box.y2() == doctest::Approx((P(1, 1) * 1.65 + P(1, 2) * z + P(1, 3)) / w).epsilon(1e-12));
}

TEST_CASE("radar culls returns behind, beside or beyond, and clips what remains") {
    SceneRecord s = scene();
    s.radar = {radar_return(20, 2.0),     // behind the camera
               radar_return(10, 1.4),     // far to the side: projects right of the image
               radar_return(300, 0.0),    // beyond max_range
               radar_return(3, 0.5)};     // near and to the right: clipped
    Rng rng(1);
    const auto refs = RadarSource().references(s, rng);
    REQUIRE(refs.size() == 1);
    CHECK(refs[0].distance == doctest::Approx(3 * std::cos(0.5)));
    CHECK(refs[0].box.x2() == 640);
    CHECK(refs[0].box.y2() == 192);

    // Whatever the returns, every box is one graph::validate accepts.
    Rng draw(3);
    s.radar.clear();
    for (int i = 0; i < 2000; ++i) s.radar.push_back(radar_return(draw.uniform(0.1, 260), draw.uniform(-3.1, 3.1)));
    const auto many = RadarSource().references(s, rng);
    CHECK(many.size() > 100);
    check_valid(s, many);
}

TEST_CASE("radar takes the associated box on request, and rejects invalid returns") {
    SceneRecord s = scene();
    s.radar = {radar_return(60, 0.05)};
    s.radar[0].box = Box2D(400, 90, 420, 104);
    Rng rng(1);
    RadarOptions o;
    o.use_associated_box = true;
    CHECK(RadarSource(o).references(s, rng).at(0).box == Box2D(400, 90, 420, 104));
    CHECK(RadarSource().references(s, rng).at(0).box != Box2D(400, 90, 420, 104));

    s.radar[0].azimuth = not_a_number;
    CHECK_THROWS_WITH_AS(RadarSource().references(s, rng), doctest::Contains("non-finite"), Error);
    s.radar[0] = radar_return(-1, 0);
    CHECK_THROWS_WITH_AS(RadarSource().references(s, rng), doctest::Contains("range"), Error);
    o = {};
    o.object_height = 0;
    CHECK_THROWS_AS(RadarSource{o}, Error);
}

TEST_CASE("map landmarks are projected: points as small boxes, 3D boxes by their corners") {
    SceneRecord s = scene();
    Object3D point;
    point.type = "LanePoint";
    point.location = {2, -1, 20};
    Object3D pole;
    pole.type = "Pole";
    pole.height = 3, pole.width = 0.2, pole.length = 0.2;
    pole.location = {3, 1.6, 30};
    s.landmarks = {point, pole};
    Rng rng(1);
    const auto refs = MapSource().references(s, rng);
    REQUIRE(refs.size() == 2);
    // (2, -1, 20) projects to (370, 71): a 4 px box around it.
    CHECK(refs[0].box.x1() == doctest::Approx(368));
    CHECK(refs[0].box.y1() == doctest::Approx(69));
    CHECK(refs[0].box.x2() == doctest::Approx(372));
    CHECK(refs[0].box.y2() == doctest::Approx(73));
    CHECK(refs[0].distance == 20);
    CHECK(refs[0].kind == ReferenceKind::map);
    CHECK(refs[0].type == "LanePoint");
    // The pole spans x 2.9..3.1, y -1.4..1.6, z 29.9..30.1.
    const Box2D& b = refs[1].box;
    CHECK(b.x1() == doctest::Approx(cx + f * 2.9 / 30.1).epsilon(1e-12));
    CHECK(b.x2() == doctest::Approx(cx + f * 3.1 / 29.9).epsilon(1e-12));
    CHECK(b.y1() == doctest::Approx(cy + f * -1.4 / 29.9).epsilon(1e-12));
    CHECK(b.y2() == doctest::Approx(cy + f * 1.6 / 29.9).epsilon(1e-12));
    CHECK(refs[1].distance == 30);
    CHECK(refs[1].confidence == 1.0);
}

TEST_CASE("map culls landmarks behind the camera or outside the image") {
    SceneRecord s = scene();
    Object3D o;
    o.type = "Sign";
    o.height = 1, o.width = 0.6, o.length = 0.1;
    const auto at = [&](double x, double y, double z) {
        Object3D l = o;
        l.location = {x, y, z};
        return l;
    };
    s.landmarks = {at(0, 1, -5),     // behind
                   at(0, 1, 0.2),    // at the camera
                   at(100, 1, 10),   // far right of the image
                   at(0, 60, 10),    // below the image
                   at(6.3, 0, 10),   // straddles the right edge: clipped
                   at(0, 1, 50)};    // in view
    Rng rng(1);
    const auto refs = MapSource().references(s, rng);
    REQUIRE(refs.size() == 2);
    CHECK(refs[0].box.x2() == 640);
    CHECK(refs[0].box.x1() < 640);
    CHECK(refs[1].distance == 50);
    check_valid(s, refs);

    MapOptions near;
    near.max_range = 20;
    CHECK(MapSource(near).references(s, rng).size() == 1);
    s.landmarks[5].height = not_a_number;
    CHECK_THROWS_AS(MapSource().references(s, rng), Error);
}

namespace {

// A user's own reference type and source, outside the library.
struct Beacon {
    Box2D box;
    float distance = 0;
    ReferenceKind kind = ReferenceKind::other;
    float confidence = 0.5f;
};
struct BeaconSource {
    std::vector<Beacon> references(const SceneRecord&, Rng& rng) const {
        return {Beacon{Box2D(10, 10, 20, 20), float(rng.uniform(10, 20))}};
    }
};
struct NotASource {
    std::vector<int> references(const SceneRecord&, Rng&) const { return {}; }
};

}  // namespace

static_assert(ReferenceSource<LidarSource> && ReferenceSource<RadarSource> && ReferenceSource<MapSource>);
static_assert(ReferenceSource<BeaconSource>);
static_assert(ReferenceSource<Combined<LidarSource, RadarSource, MapSource, BeaconSource>>);
static_assert(!ReferenceSource<NotASource> && !ReferenceSource<int>);

TEST_CASE("Combined merges its sources in order, each reference with its kind and confidence") {
    SceneRecord s = scene();
    s.detections = {object("Car", 15), object("Car", 25)};
    s.radar = {radar_return(120, 0.0)};
    Object3D point;
    point.type = "Pole";
    point.location = {0, 0, 40};
    s.landmarks = {point};
    LidarOptions noisy;
    noisy.noise_absolute = 0.3;
    const Combined all{MapSource(), LidarSource(noisy), BeaconSource(), RadarSource()};

    Rng rng(5);
    const auto refs = all.references(s, rng);
    REQUIRE(refs.size() == 5);
    const ReferenceKind kinds[] = {ReferenceKind::map, ReferenceKind::lidar, ReferenceKind::lidar,
                                   ReferenceKind::other, ReferenceKind::radar};
    for (int i = 0; i < 5; ++i) CHECK(refs[i].kind == kinds[i]);
    CHECK(refs[3].confidence == 0.5);
    CHECK(refs[4].confidence == doctest::Approx(RadarSource().confidence(s.radar[0])));

    // The same as running the sources one after the other on one generator.
    Rng one(5);
    std::vector<Reference> expected = collect_references(MapSource(), s, one);
    for (const auto& part : {collect_references(LidarSource(noisy), s, one), collect_references(BeaconSource(), s, one),
                             collect_references(RadarSource(), s, one)})
        expected.insert(expected.end(), part.begin(), part.end());
    REQUIRE(expected.size() == refs.size());
    for (std::size_t i = 0; i < refs.size(); ++i) {
        CHECK(refs[i].distance == expected[i].distance);
        CHECK(refs[i].box == expected[i].box);
    }
    CHECK(all.source<1>().options().noise_absolute == 0.3);
}

namespace {
// A user's sensor with a kind of its own, its class kept, and a source whose output breaks the
// contract (a NaN distance) to be caught where it is collected.
struct V2VReference {
    Box2D box;
    double distance = 0;
    ReferenceKind kind = reference_kind("v2v");
    double confidence = 0.7;
    std::string type = "Van";
};
struct V2VSource {
    double distance = 30;
    std::vector<V2VReference> references(const SceneRecord&, Rng&) const { return {V2VReference{Box2D(10, 10, 30, 25), distance}}; }
};
}  // namespace

TEST_CASE("a user's reference kind is named, kept with its class and confidence, and told apart by ReferenceConfidence") {
    const ReferenceKind v2v = reference_kind("v2v");
    CHECK(static_cast<int>(v2v) >= reference_kind_count);
    CHECK(reference_kind("v2v") == v2v);
    CHECK(reference_kind("radar") == ReferenceKind::radar);
    CHECK(to_string(v2v) == "v2v");
    CHECK(is_known(v2v));
    CHECK_THROWS_WITH_AS(reference_kind(""), doctest::Contains("needs a name"), Error);

    Rng rng(1);
    const auto refs = collect_references(V2VSource{}, scene(), rng);
    REQUIRE(refs.size() == 1);
    CHECK(refs[0].kind == v2v);
    CHECK(refs[0].type == "Van");
    CHECK(refs[0].confidence == 0.7);

    // The geometric pair features give every kind from `other` up one slot; ReferenceConfidence
    // has a slot per kind and the confidence.
    Frame frame;
    frame.id = "v2v";
    frame.camera = Camera::pinhole(f, f, cx, cy);
    frame.width = 640, frame.height = 192;
    frame.targets = {Target{Box2D(300, 90, 310, 98), "Car", 80.0}};
    frame.references = {refs[0], Reference{Box2D(50, 60, 90, 90), 20, ReferenceKind::map, 0.25, "Pole"}};
    graph::Graph g;
    const Frame* p = &frame;
    graph::build(std::span<const Frame* const>(&p, 1), {}, {}, g);
    REQUIRE(g.pairs() == 2);
    const Matrix ratio = graph::geo_ratio_features(g);
    const Matrix trust = graph::reference_confidence_features(g);
    const int kinds_at = 9 + graph::object_class_count;
    for (int q = 0; q < g.pairs(); ++q) {
        const bool user = g.pair_ref[q] == 0;  // the v2v reference, else the map one
        CAPTURE(q);
        CHECK(ratio(q, kinds_at + (user ? 3 : 2)) == 1.0f);  // v2v shares `other`'s slot
        CHECK(ratio.row(q).segment(kinds_at, reference_kind_count).sum() == 1.0f);
        CHECK(trust(q, 0) == doctest::Approx(user ? 0.7 : 0.25));
        CHECK(trust(q, 1 + static_cast<int>(user ? v2v : ReferenceKind::map)) == 1.0f);
        CHECK(trust.row(q).sum() == doctest::Approx(user ? 1.7 : 1.25));
    }
}

TEST_CASE("collect_references checks a source's output and names the source") {
    Rng rng(1);
    CHECK_THROWS_WITH_AS(collect_references(V2VSource{not_a_number}, scene(), rng),
                         doctest::Contains("V2VSource (scene 'hand') reference 0: distance must be finite and positive, got nan"),
                         Error);
    CHECK_THROWS_WITH_AS(collect_references(V2VSource{-4}, scene(), rng), doctest::Contains("got -4"), Error);
    // Inside Combined the failing source is named, not the combination.
    CHECK_THROWS_WITH_AS(Combined(MapSource(), V2VSource{not_a_number}).references(scene(), rng),
                         doctest::Contains("V2VSource (scene 'hand') reference 0"), Error);
}

namespace {

TrackObservation seen(int track, double distance, double age, bool measured, Box2D box = Box2D(100, 80, 140, 110)) {
    return TrackObservation{box, distance, "Car", 0.8, PastObservation{track, age, 3.0, measured, measured ? 0.0 : 2.0}};
}

}  // namespace

TEST_CASE("TrackHistory keeps per track the farthest LiDAR measurements and the latest estimates") {
    SceneRecord s = scene();
    s.history = {seen(4, 30, 2.0, true), seen(4, 38, 1.0, true), seen(4, 35, 0.5, true), seen(4, 60, 0.1, false),
                 seen(4, 58, 0.2, false), seen(9, 20, 0.3, true), seen(9, 39, 40.0, true),
                 seen(9, 25, 1.0, true, Box2D(700, 10, 720, 30))};  // outside the 640 x 192 image
    Rng rng(1);
    const TrackHistory history(TrackHistoryOptions{.measured = 2, .estimates = 1, .max_age = 30});
    const auto refs = collect_references(history, s, rng);
    REQUIRE(refs.size() == 4);
    // Track 4: the two farthest measured (38, 35), then the latest estimate (0.1 s old).
    CHECK(refs[0].distance == 38);
    CHECK(refs[1].distance == 35);
    CHECK(refs[2].distance == 60);
    for (int i = 0; i < 2; ++i) CHECK(refs[std::size_t(i)].kind == reference_kind("past"));
    CHECK(refs[2].kind == reference_kind("estimate"));
    CHECK(refs[2].past->spread == 2.0);
    CHECK(!refs[2].past->measured);
    // Track 9: the 40 s old one is past max_age, the one outside the image has no box.
    CHECK(refs[3].distance == 20);
    CHECK(refs[3].past->track == 9);
    CHECK(refs[3].past->age == 0.3);
    CHECK(refs[3].past->ego_advance == 3.0);
    CHECK(refs[3].confidence == 0.8);

    // The references pass graph::validate and reach the graph with their past.
    Frame frame;
    frame.id = "hand";
    frame.camera = s.camera;
    frame.width = s.width, frame.height = s.height;
    frame.targets.push_back(Target{Box2D(110, 85, 130, 100), "Car", 50.0, 4});
    frame.references = refs;
    const graph::Graph g = graph::build(frame, {});
    REQUIRE(g.ref_past.size() == 4);
    CHECK(g.target_track[0] == 4);
    CHECK(g.ref_past[3].track == 9);
    // Track 9's past is no reference of track 4's target: only track 4's own past pairs with it.
    CHECK(g.pairs() == int(std::count_if(refs.begin(), refs.end(), [](const Reference& r) { return r.past->track == 4; })));
    CHECK(g.pairs() == 3);
    for (int p = 0; p < g.pairs(); ++p) CHECK(g.ref_past[std::size_t(g.pair_ref[p])].track == 4);

    // Bad history: no track, a non-positive distance; bad options.
    SceneRecord bad = scene();
    bad.history = {seen(-1, 30, 1, true)};
    CHECK_THROWS_WITH_AS(collect_references(history, bad, rng), doctest::Contains("history 0 has no track id"), r4d::Error);
    bad.history = {seen(2, not_a_number, 1, true)};
    CHECK_THROWS_WITH_AS(collect_references(history, bad, rng), doctest::Contains("finite positive distance"), r4d::Error);
    CHECK_THROWS_WITH_AS(TrackHistory(TrackHistoryOptions{.measured = -1}), doctest::Contains("measured must be"), r4d::Error);
    frame.references[0].past->age = not_a_number;
    CHECK_THROWS_WITH_AS(graph::validate(frame), doctest::Contains("past observation's age"), r4d::Error);
}
