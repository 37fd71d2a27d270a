// A C++ host of libmdwt: builds a volume from its own buffer, renders it and checks
// the picture. Compiled against include/mdwt.h and linked with libmdwt by
// scripts/test_bindings.sh (and checked for syntax by `cargo test -p mdwt-capi`).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "mdwt.h"

namespace {

// A failed call ends the program with its message.
void check(MdwtStatus status, const char *what) {
    if (status != MDWT_STATUS_OK) {
        std::fprintf(stderr, "smoke: %s: status %d: %s\n", what, static_cast<int>(status),
                     mdwt_last_error());
        std::exit(1);
    }
}

}  // namespace

int main() {
    const uint32_t dims[3] = {16, 16, 16};
    std::vector<float> density(16 * 16 * 16);
    for (uint32_t z = 0; z < 16; ++z)
        for (uint32_t y = 0; y < 16; ++y)
            for (uint32_t x = 0; x < 16; ++x) {
                float dx = x - 7.5f, dy = y - 7.5f, dz = z - 7.5f;
                density[x + 16 * (y + 16 * z)] = std::exp(-(dx * dx + dy * dy + dz * dz) / 20.0f);
            }
    MdwtChannel channel = {density.data(), MDWT_SCALAR_TYPE_FLOAT32, "density"};
    MdwtScene *scene = nullptr;
    check(mdwt_scene_from_channels(&channel, 1, dims, nullptr, &scene), "scene");

    MdwtSettings settings;
    check(mdwt_settings_default(&settings), "settings");
    settings.width = 32;
    settings.spp = 4;
    MdwtRenderer *renderer = nullptr;
    check(mdwt_renderer_create(scene, &settings, &renderer), "renderer");
    check(mdwt_scene_free(scene), "free scene");
    check(mdwt_renderer_render(renderer), "render");

    uint32_t width = 0, height = 0;
    check(mdwt_renderer_size(renderer, &width, &height), "size");
    std::vector<float> rgba(4u * width * height);
    check(mdwt_renderer_image(renderer, rgba.data(), rgba.size()), "image");
    const float centre = rgba[4 * (width * (height / 2) + width / 2) + 3];
    const float corner = rgba[3];
    check(mdwt_renderer_free(renderer), "free renderer");
    // The density buffer was borrowed: it is released only now.
    if (!(centre > 0.05f && corner < centre)) {
        std::fprintf(stderr, "smoke: unexpected alpha: centre %g, corner %g\n", centre, corner);
        return 1;
    }
    std::printf("smoke: libmdwt %s from C++: %ux%u, alpha %.3f at the centre\n", mdwt_version(),
                width, height, centre);
    return 0;
}
