#pragma once
// Reference sources: LiDAR, radar, map and the track history, their combination, and the
// ReferenceSource contract a user's own source meets.
#include "r4d/references/combined.hpp"
#include "r4d/references/lidar.hpp"
#include "r4d/references/map.hpp"
#include "r4d/references/projection.hpp"
#include "r4d/references/radar.hpp"
#include "r4d/references/scene.hpp"
#include "r4d/references/track_history.hpp"
