// Test kernel: one Philox block per invocation, for the CPU-vs-GPU bit-identity test.
struct Keys {
    counter: vec4<u32>,
    key: vec2<u32>,
    pad: vec2<u32>,
}

@group(0) @binding(0) var<storage, read> keys: array<Keys>;
@group(0) @binding(1) var<storage, read_write> words: array<vec4<u32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&keys)) {
        return;
    }
    words[i] = philox4x32_10(keys[i].counter, keys[i].key);
}
