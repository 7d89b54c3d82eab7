// Load a .glb with tinygltf and print, as JSON, every mesh's morph targets:
// names (mesh.extras.targetNames), per primitive the target count, and per target
// the densified POSITION delta of every vertex (tinygltf does not apply sparse accessors).
#include <tiny_gltf.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

static std::vector<float> read_vec3(const tinygltf::Model &m, int index) {
    const tinygltf::Accessor &a = m.accessors[index];
    std::vector<float> out(a.count * 3, 0.0f);
    auto copy_view = [&](int view, size_t offset, size_t count, int ctype, std::vector<unsigned> *idx,
                         std::vector<float> *val) {
        const tinygltf::BufferView &bv = m.bufferViews[view];
        const unsigned char *p = m.buffers[bv.buffer].data.data() + bv.byteOffset + offset;
        for (size_t i = 0; i < count; ++i) {
            if (idx) {
                unsigned v = ctype == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ? ((const unsigned short *)p)[i]
                           : ctype == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ? p[i] : ((const unsigned *)p)[i];
                idx->push_back(v);
            } else {
                for (int k = 0; k < 3; ++k) val->push_back(((const float *)p)[3 * i + k]);
            }
        }
    };
    if (a.bufferView >= 0) {
        std::vector<float> v;
        copy_view(a.bufferView, a.byteOffset, a.count, a.componentType, nullptr, &v);
        out = v;
    }
    if (a.sparse.isSparse) {
        std::vector<unsigned> idx;
        std::vector<float> val;
        copy_view(a.sparse.indices.bufferView, a.sparse.indices.byteOffset, a.sparse.count,
                  a.sparse.indices.componentType, &idx, nullptr);
        copy_view(a.sparse.values.bufferView, a.sparse.values.byteOffset, a.sparse.count, 0, nullptr, &val);
        for (size_t i = 0; i < idx.size(); ++i)
            for (int k = 0; k < 3; ++k) out[3 * idx[i] + k] = val[3 * i + k];
    }
    return out;
}

int main(int argc, char **argv) {
    tinygltf::Model model;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    if (!loader.LoadBinaryFromFile(&model, &err, &warn, argv[1])) {
        std::fprintf(stderr, "load failed: %s\n", err.c_str());
        return 1;
    }
    std::printf("{\"warnings\": %d, \"animations\": %zu, \"meshes\": [", warn.empty() ? 0 : 1, model.animations.size());
    for (size_t mi = 0; mi < model.meshes.size(); ++mi) {
        const tinygltf::Mesh &mesh = model.meshes[mi];
        std::printf("%s{\"names\": [", mi ? "," : "");
        if (mesh.extras.Has("targetNames")) {
            const tinygltf::Value &names = mesh.extras.Get("targetNames");
            for (size_t i = 0; i < names.ArrayLen(); ++i)
                std::printf("%s\"%s\"", i ? "," : "", names.Get(int(i)).Get<std::string>().c_str());
        }
        std::printf("], \"weights\": %zu, \"primitives\": [", mesh.weights.size());
        for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
            const tinygltf::Primitive &prim = mesh.primitives[pi];
            std::printf("%s{\"targets\": [", pi ? "," : "");
            for (size_t ti = 0; ti < prim.targets.size(); ++ti) {
                std::vector<float> d = read_vec3(model, prim.targets[ti].at("POSITION"));
                std::printf("%s[", ti ? "," : "");
                for (size_t i = 0; i < d.size(); ++i) std::printf("%s%.9g", i ? "," : "", d[i]);
                std::printf("]");
            }
            std::printf("]}");
        }
        std::printf("]}");
    }
    std::printf("]}\n");
    return 0;
}
