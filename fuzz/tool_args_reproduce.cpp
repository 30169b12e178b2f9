// r4d-reproduce's argument parser, for fuzz_tool_args (the tool without its main).
#define R4D_TOOL_NO_MAIN
#include "../apps/r4d-reproduce/main.cpp"

void parse_r4d_reproduce_args(int argc, char** argv) {
    const Args a = parse(argc, argv);
    (void)scale_named(a.quick ? "quick" : a.get("--scale", "standard"));
}
