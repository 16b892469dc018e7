/*
 * A terrain height map a user brings (terrain = 3 of RoverPlant), sampled for the
 * rigid-ground contact laws and as the SCM grid's initial surface.
 *
 * Included by cosim_runtime.c when the build found the model's heightmap port
 * (fmus/heightmap_port.py: COSIM_MAP_WHEELS > 0 and the tables cosim_map_vr_*).
 * The orchestrator writes the map into the FMU's resources directory as
 * resources/heightmap.bin (cosim/core/heightmap.py writes the same layout):
 *
 *   8 bytes  "RCHMAP01"
 *   int32    nx, ny             number of columns (x) and rows (y), >= 2 each
 *   float64  cell, x0, y0       spacing [m]; element (j, i) sits at (x0 + i cell, y0 + j cell)
 *   float64  z[ny][nx]          heights [m], row-major in j, little-endian
 *
 * Between the elements the surface is bilinear; its slope is that of the
 * bilinear patch (continuous along a cell edge, with kinks across). Beyond the
 * map the edge values continue level (slope 0 across the edge).
 */

#include <ctype.h>
#include <stdint.h>

#define COSIM_MAP_MAGIC "RCHMAP01"

typedef struct {
    int nx, ny;
    double cell, x0, y0;
    double* z;          /* NULL: no map loaded */
} CosimHeightmap;

static void cosim_heightmap_free(CosimHeightmap* map) {
    free(map->z);
    map->z = NULL;
}

/* The local path of a file URI (file:///a/b%20c -> /a/b c) into out; 0 if it is not one. */
static int cosim_uri_path(const char* uri, char* out, size_t size) {
    const char* p = uri;
    if (!p || strncmp(p, "file:", 5) != 0) return 0;
    p += 5;
    if (strncmp(p, "///", 3) == 0) p += 2;          /* file:///path */
    else if (strncmp(p, "//localhost/", 12) == 0) p += 11;
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            out[n++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    out[n] = '\0';
    return 1;
}

/* Load resources/heightmap.bin. Returns 0, or -1 with a one-line message. */
static int cosim_heightmap_load(CosimHeightmap* map, const char* resources_uri, char* message,
                                size_t size) {
    char path[4096];
    cosim_heightmap_free(map);
    if (!cosim_uri_path(resources_uri, path, sizeof path - 32)) {
        snprintf(message, size, "terrain = 3 (height map): the FMU was instantiated without a "
                 "file resource location");
        return -1;
    }
    strcat(path, "/heightmap.bin");
    FILE* f = fopen(path, "rb");
    if (!f) {
        snprintf(message, size, "terrain = 3 (height map): %s: cannot be opened (the "
                 "orchestrator writes it from the scenario's plant.heightmap)", path);
        return -1;
    }
    char magic[8];
    int32_t n[2];
    double geometry[3];
    int ok = fread(magic, 1, 8, f) == 8 && memcmp(magic, COSIM_MAP_MAGIC, 8) == 0
             && fread(n, sizeof(int32_t), 2, f) == 2 && n[0] >= 2 && n[1] >= 2
             && n[0] <= 100000 && n[1] <= 100000
             && fread(geometry, sizeof(double), 3, f) == 3
             && geometry[0] > 0 && isfinite(geometry[0]) && isfinite(geometry[1])
             && isfinite(geometry[2]);
    size_t count = ok ? (size_t)n[0] * (size_t)n[1] : 0;
    map->z = ok ? malloc(sizeof(double) * count) : NULL;
    ok = ok && map->z && fread(map->z, sizeof(double), count, f) == count;
    for (size_t k = 0; ok && k < count; k++) ok = isfinite(map->z[k]);
    fclose(f);
    if (!ok) {
        cosim_heightmap_free(map);
        snprintf(message, size, "terrain = 3 (height map): %s: not a height map of finite "
                 "values in the layout of fmus/runtime/cosim_heightmap.c", path);
        return -1;
    }
    map->nx = n[0];
    map->ny = n[1];
    map->cell = geometry[0];
    map->x0 = geometry[1];
    map->y0 = geometry[2];
    return 0;
}

/* Cell index and fraction along one axis, clamped to the map; *inside is 0 beyond it. */
static void cosim_heightmap_axis(double u, int n, int* k, double* frac, int* inside) {
    *inside = u >= 0.0 && u <= (double)(n - 1);
    double c = u < 0.0 ? 0.0 : (u > (double)(n - 1) ? (double)(n - 1) : u);
    int i = (int)floor(c);
    if (i > n - 2) i = n - 2;
    *k = i;
    *frac = c - (double)i;
}

/* Height z and slopes dz/dx, dz/dy of the bilinear surface at (x, y). */
static void cosim_heightmap_sample(const CosimHeightmap* map, double x, double y, double* z,
                                   double* dzdx, double* dzdy) {
    int i, j, in_x, in_y;
    double fx, fy;
    cosim_heightmap_axis((x - map->x0) / map->cell, map->nx, &i, &fx, &in_x);
    cosim_heightmap_axis((y - map->y0) / map->cell, map->ny, &j, &fy, &in_y);
    const double* row0 = map->z + (size_t)j * (size_t)map->nx;
    const double* row1 = row0 + map->nx;
    double z00 = row0[i], z10 = row0[i + 1], z01 = row1[i], z11 = row1[i + 1];
    *z = (z00 * (1 - fx) + z10 * fx) * (1 - fy) + (z01 * (1 - fx) + z11 * fx) * fy;
    *dzdx = in_x ? ((z10 - z00) * (1 - fy) + (z11 - z01) * fy) / map->cell : 0.0;
    *dzdy = in_y ? ((z01 - z00) * (1 - fx) + (z11 - z10) * fx) / map->cell : 0.0;
}

/* scm_height_fn over a loaded map. */
static double cosim_heightmap_height(double x, double y, void* user) {
    double z, dzdx, dzdy;
    cosim_heightmap_sample((const CosimHeightmap*)user, x, y, &z, &dzdx, &dzdy);
    return z;
}

#if COSIM_MAP_WHEELS > 0
/* Fill the model's map_height, map_slope_x, map_slope_y at its contact points (the
 * caller ran the algebraic passes that make them fresh). */
static void cosim_heightmap_fill(const CosimHeightmap* map, ModelInstance* m) {
    for (int i = 0; i < COSIM_MAP_WHEELS; i++) {
        double x = 0, y = 0, z, dzdx, dzdy;
        get_real_by_vr(m, cosim_map_vr_point_x[i], &x);
        get_real_by_vr(m, cosim_map_vr_point_y[i], &y);
        cosim_heightmap_sample(map, x, y, &z, &dzdx, &dzdy);
        set_real_by_vr(m, cosim_map_vr_height[i], z);
        set_real_by_vr(m, cosim_map_vr_slope_x[i], dzdx);
        set_real_by_vr(m, cosim_map_vr_slope_y[i], dzdy);
    }
}
#endif
