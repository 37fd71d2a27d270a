/*
 * render.c: a C host of libmdwt.
 *
 *   render BRAIN_FILE T1_RAW T1_TF_JSON OUT_DIR
 *
 * 1. Loads BRAIN_FILE (any file `mdwt render` accepts; here the NIfTI brain) by path and
 *    renders it as `mdwt render BRAIN_FILE --width 64 --spp 8 --seed 7` would, writing
 *    the floats it copied out (OUT_DIR/c_path.f32, RGBA, row 0 at the top) and the EXR
 *    the library writes (OUT_DIR/c_path.exr).
 * 2. Reads the raw 99 x 117 x 95 uint8 T1 volume into its own buffer, lends it to the
 *    library with a transfer function given as JSON text, and renders it as
 *    `mdwt render --raw T1_RAW --spacing 2,2,2 --tf T1_TF_JSON --camera ...` would
 *    (OUT_DIR/c_buffer.f32).
 * 3. Changes the transfer function and the camera in place and renders again.
 *
 * scripts/test_bindings.sh compiles it against include/mdwt.h and libmdwt and checks
 * its pixels against the command line's, bit for bit.
 */
#include <stdio.h>
#include <stdlib.h>

#include "mdwt.h"

/* A failed call ends the program with the library's message. */
static void check(MdwtStatus status, const char *what) {
    if (status != MDWT_STATUS_OK) {
        fprintf(stderr, "render: %s: status %d: %s\n", what, (int)status, mdwt_last_error());
        exit(1);
    }
}

/* The whole of a file, NUL-terminated; *size its length. */
static char *read_file(const char *path, size_t *size) {
    FILE *f = fopen(path, "rb");
    char *data;
    long n;
    if (!f || fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fprintf(stderr, "render: cannot read %s\n", path);
        exit(1);
    }
    data = malloc((size_t)n + 1);
    if (!data || fread(data, 1, (size_t)n, f) != (size_t)n) {
        fprintf(stderr, "render: cannot read %s\n", path);
        exit(1);
    }
    data[n] = '\0';
    fclose(f);
    *size = (size_t)n;
    return data;
}

/* Copies the picture out of the renderer and writes the floats to dir/name. */
static void dump(const MdwtRenderer *renderer, const char *dir, const char *name) {
    uint32_t width, height;
    size_t count;
    float *rgba;
    char path[4096];
    FILE *f;
    check(mdwt_renderer_size(renderer, &width, &height), "size");
    count = 4u * (size_t)width * height;
    rgba = malloc(count * sizeof *rgba);
    if (!rgba) {
        fprintf(stderr, "render: out of memory\n");
        exit(1);
    }
    check(mdwt_renderer_image(renderer, rgba, count), "image");
    snprintf(path, sizeof path, "%s/%s", dir, name);
    f = fopen(path, "wb");
    if (!f || fwrite(rgba, sizeof *rgba, count, f) != count || fclose(f) != 0) {
        fprintf(stderr, "render: cannot write %s\n", path);
        exit(1);
    }
    printf("render: wrote %s (%ux%u RGBA floats)\n", path, width, height);
    free(rgba);
}

int main(int argc, char **argv) {
    MdwtSettings settings;
    MdwtLoadOptions options;
    MdwtScene *scene = NULL;
    MdwtRenderer *renderer = NULL;
    char path[4096];
    uint32_t done = 0;
    size_t voxel_bytes, tf_bytes;
    unsigned char *voxels;
    char *tf_json;
    const char *tfs[1];
    const uint32_t dims[3] = {99, 117, 95};
    MdwtChannel t1;
    const MdwtCamera camera = {{-260, 300, 230}, {99, 117, 95}, {0, 0, 1}, 30};
    MdwtStatus status;

    if (argc != 5) {
        fprintf(stderr, "usage: render BRAIN_FILE T1_RAW T1_TF_JSON OUT_DIR\n");
        return 2;
    }
    printf("render: libmdwt %s\n", mdwt_version());

    /* 1. A file, loaded by path. */
    check(mdwt_settings_default(&settings), "settings");
    settings.width = 64;
    settings.spp = 8;
    settings.seed = 7;
    check(mdwt_scene_load(argv[1], NULL, &scene), argv[1]);
    check(mdwt_renderer_create(scene, &settings, &renderer), "renderer");
    check(mdwt_renderer_render(renderer), "render");
    dump(renderer, argv[4], "c_path.f32");
    snprintf(path, sizeof path, "%s/c_path.exr", argv[4]);
    check(mdwt_renderer_save(renderer, path), "save");
    check(mdwt_renderer_free(renderer), "free renderer");
    check(mdwt_scene_free(scene), "free scene");

    /* 2. A buffer this program owns, borrowed by the library until the scene and the
     *    renderer are freed. */
    voxels = (unsigned char *)read_file(argv[2], &voxel_bytes);
    if (voxel_bytes != (size_t)dims[0] * dims[1] * dims[2]) {
        fprintf(stderr, "render: %s is %lu bytes, not 99 x 117 x 95\n", argv[2],
                (unsigned long)voxel_bytes);
        return 1;
    }
    tf_json = read_file(argv[3], &tf_bytes);
    t1.data = voxels;
    t1.scalar_type = MDWT_SCALAR_TYPE_UINT8;
    t1.name = "t1";
    check(mdwt_load_options_default(&options), "options");
    options.spacing[0] = options.spacing[1] = options.spacing[2] = 2.0f;
    tfs[0] = tf_json;
    options.tfs = tfs;
    options.tf_count = 1;
    check(mdwt_scene_from_channels(&t1, 1, dims, &options, &scene), "scene from channels");
    free(tf_json); /* read during the call only */
    settings.has_camera = 1;
    settings.camera = camera;
    check(mdwt_renderer_create(scene, &settings, &renderer), "renderer");
    check(mdwt_renderer_render(renderer), "render");
    dump(renderer, argv[4], "c_buffer.f32");

    /* 3. Live changes: a built-in colour map for channel 0 and another view. */
    check(mdwt_renderer_set_transfer_function(renderer, 0, 0, "magma"), "set tf");
    check(mdwt_renderer_render_pass(renderer, 2), "pass");
    check(mdwt_renderer_samples_done(renderer, &done), "samples");
    if (done != 2) {
        fprintf(stderr, "render: %u samples after a TF change and a pass of 2\n", done);
        return 1;
    }
    snprintf(path, sizeof path, "%s/c_magma.png", argv[4]);
    check(mdwt_renderer_save(renderer, path), "save");
    printf("render: wrote %s\n", path);

    /* Errors are status codes with a message. */
    status = mdwt_scene_load("no/such/volume.nii.gz", NULL, &scene);
    if (status != MDWT_STATUS_NOT_FOUND || scene != NULL) {
        fprintf(stderr, "render: a missing file gave status %d\n", (int)status);
        return 1;
    }
    printf("render: a missing file: %s\n", mdwt_last_error());

    check(mdwt_renderer_free(renderer), "free renderer");
    check(mdwt_scene_free(scene), "free scene");
    free(voxels); /* no scene or renderer holds it any more */
    return 0;
}
