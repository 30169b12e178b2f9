// r4d-kitti's argument parser, for fuzz_tool_args (the tool without its main).
#define R4D_TOOL_NO_MAIN
#include "../apps/r4d-kitti/r4d_kitti.cpp"

void parse_r4d_kitti_args(int argc, char** argv) {
    const std::string_view command = argc > 1 ? argv[1] : "";
    if (command == "stats" || command == "splits") (void)parse_options(command, argc, argv);
}
