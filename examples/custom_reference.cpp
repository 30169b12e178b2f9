// custom_reference: a user's own reference type and source, plugged into r4d without touching
// the library (see docs/estimator.md).
//
// The reference: a V2V message, in which another vehicle reports the distance its GPS puts it at
// and the image box the ego camera associated with it. The source: the messages received for
// one frame, which it reads from the frame's SceneRecord (under extra["v2v"]), with the GPS error
// drawn from the frame's generator. Both meet r4d's concepts (ReferenceLike, ReferenceSource), so
// Combined merges the source with the library's LiDAR and the estimator reads the result like any
// other reference. On a KITTI-format root the loader does the same per frame (a source given to
// load_frames adds to the LiDAR, radar and map sources its options ask for):
//     data::load_frames(root, "train", v2v::Source(),
//                       {.read_scene = [](const auto& root, r4d::SceneRecord& s) { s.extra["v2v"] = read_inbox(root, s.id); }});
#include <r4d/estimator.hpp>
#include <r4d/references/references.hpp>

#include <cstdio>
#include <exception>
#include <string>
#include <vector>

namespace v2v {

// A ReferenceLike type of the user's: box, distance, kind and confidence, plus what it likes.
// Its kind is its own (named "v2v", told apart from LiDAR's by ReferenceConfidence), and its
// `type` (the sender's class) is kept as the reference's class.
struct Message {
    r4d::Box2D box;
    double distance = 0;                              // metres along the optical axis, from GPS
    r4d::ReferenceKind kind = r4d::reference_kind("v2v");
    double confidence = 1;                            // from the GPS fix quality
    std::string sender;
    std::string type = "Car";                         // the sender's class, from its message
};

using Inbox = std::vector<Message>;

// A ReferenceSource of the user's: the frame's inbox (scene.extra["v2v"]), GPS noise from the
// frame's generator, messages whose box leaves the image dropped (what graph::validate asks of
// every reference).
struct Source {
    double gps_sigma = 1.5;  // metres

    std::vector<Message> references(const r4d::SceneRecord& scene, r4d::Rng& rng) const {
        std::vector<Message> out;
        for (Message m : scene.extra_as<Inbox>("v2v")) {
            const r4d::Box2D box = m.box.clipped(scene.width, scene.height);
            if (box.empty()) continue;
            m.box = box;
            m.distance += gps_sigma * rng.normal();
            m.confidence = 1.0 / (1.0 + gps_sigma);  // enters the model through ReferenceConfidence
            out.push_back(m);
        }
        return out;
    }
};

}  // namespace v2v

static_assert(r4d::ReferenceLike<v2v::Message>);
static_assert(r4d::ReferenceSource<v2v::Source>);

using GeometryR4D = r4d::Estimator<r4d::backbone::None, r4d::nodes<r4d::BoxEmbedding<16>>,
                                   r4d::edges<r4d::SharedReference, r4d::GeoDistance<16>, r4d::ReferenceConfidence<8>>,
                                   r4d::fusion::Attention<2, 16>, r4d::heads<r4d::AbsoluteHead>>;

int main() try {
    {
        // One frame of a 640 x 192 camera: a LiDAR detection at 25 m and two V2V messages, one of
        // a vehicle far down the road and one from a car outside the field of view.
        r4d::SceneRecord scene;
        scene.id = "v2v-demo";
        scene.camera = r4d::Camera::pinhole(370, 370, 320, 96);
        scene.width = 640, scene.height = 192;
        r4d::Object3D car;
        car.type = "Car";
        car.box = r4d::Box2D(250, 100, 300, 130);
        car.height = 1.5, car.width = 1.8, car.length = 4.2;
        car.location = {-1.5, 1.65, 25};
        scene.detections = {car};
        const r4d::ReferenceKind v2v_kind = r4d::reference_kind("v2v");
        scene.extra["v2v"] = v2v::Inbox{{r4d::Box2D(352, 92, 362, 99), 95, v2v_kind, 1, "truck-17", "Truck"},
                                        {r4d::Box2D(700, 90, 760, 120), 30, v2v_kind, 1, "car-3", "Car"}};

        const r4d::Combined sources{r4d::LidarSource(), v2v::Source{}};
        r4d::Rng rng(2022);
        r4d::Frame frame;
        frame.id = scene.id;
        frame.camera = scene.camera;
        frame.width = scene.width, frame.height = scene.height;
        frame.targets.push_back({r4d::Box2D(330, 93, 338, 98), "Car", std::nullopt});
        frame.references = r4d::collect_references(sources, scene, rng);

        GeometryR4D estimator;  // untrained: the numbers show the wiring, not a fitted model
        const auto predictions = estimator.predict(frame);
        std::printf("%s\n", estimator.signature().c_str());
        for (std::size_t t = 0; t < predictions.size(); ++t) {
            const auto& p = predictions[t];
            std::printf("target %zu: predicted distance %.2f m; attention weights:\n", t, p.distance);
            for (std::size_t k = 0; k < p.references.size(); ++k) {
                const r4d::Reference& r = frame.references[static_cast<std::size_t>(p.references[k])];
                std::printf("  reference %d (%s %s, %.1f m, confidence %.2f): %.4f\n", p.references[k],
                            r4d::to_string(r.kind).c_str(), r.type.c_str(), r.distance, r.confidence, p.weights[k]);
            }
        }
        return 0;
    }
} catch (const std::exception& e) {  // r4d::Error says what and where, on one line
    std::fprintf(stderr, "custom_reference: %s\n", e.what());
    return 1;
}
