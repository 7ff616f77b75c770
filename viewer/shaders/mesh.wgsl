// The viewer's 3D view: lit meshes and landmark markers, depth-tested together.
// Host twin of the vertex transform: `Camera::project` in src/camera.rs.

struct Globals {
    view: mat4x4<f32>,
    proj: mat4x4<f32>,
    // x: marker radius (px), y, z: target size (px), w: marker lift towards the camera
    marker: vec4<f32>,
};

struct Item {
    // xyz: camera-space shift
    shift: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(1) @binding(0) var<uniform> item: Item;

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) cam: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec3<f32>,
};

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    return select(pow((c + 0.055) / 1.055, vec3(2.4)), c / 12.92, c <= vec3(0.04045));
}

@vertex
fn vs_mesh(@location(0) p: vec3<f32>, @location(1) n: vec3<f32>, @location(2) c: vec4<f32>) -> MeshOut {
    var out: MeshOut;
    let cam = (g.view * vec4(p, 1.0)).xyz + item.shift.xyz;
    out.clip = g.proj * vec4(cam, 1.0);
    out.cam = cam;
    out.normal = (g.view * vec4(n, 0.0)).xyz;
    out.colour = srgb_to_linear(c.rgb);
    return out;
}

// Lights live in camera space (they turn with the viewer): a key light from the upper left,
// a weaker fill from the right, ambient, and a little specular so that shape reads.
@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    let v = normalize(-in.cam);
    var n = in.normal;
    if dot(n, n) < 1e-30 {
        n = v;
    }
    n = normalize(n);
    // Scans come with either winding and with holes: light both sides alike.
    if dot(n, v) < 0.0 {
        n = -n;
    }
    let key = normalize(vec3(-0.35, 0.45, 0.82));
    let fill = normalize(vec3(0.6, -0.1, 0.8));
    let diffuse = 0.16 + 0.72 * max(dot(n, key), 0.0) + 0.28 * max(dot(n, fill), 0.0);
    let spec = 0.10 * pow(max(dot(n, normalize(key + v)), 0.0), 40.0);
    return vec4(in.colour * diffuse + vec3(spec), 1.0);
}

struct MarkerOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_marker(@builtin(vertex_index) vi: u32, @location(0) p: vec3<f32>) -> MarkerOut {
    var corners = array<vec2<f32>, 6>(
        vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
        vec2(-1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0),
    );
    let corner = corners[vi];
    var cam = (g.view * vec4(p, 1.0)).xyz;
    // Lifted towards the camera so that a landmark on the surface is not hidden by it.
    cam = cam + normalize(-cam) * g.marker.w;
    var clip = g.proj * vec4(cam, 1.0);
    clip.x += corner.x * g.marker.x * 2.0 / g.marker.y * clip.w;
    clip.y += corner.y * g.marker.x * 2.0 / g.marker.z * clip.w;
    var out: MarkerOut;
    out.clip = clip;
    out.uv = corner;
    return out;
}

@fragment
fn fs_marker(in: MarkerOut) -> @location(0) vec4<f32> {
    let r2 = dot(in.uv, in.uv);
    if r2 > 1.0 {
        discard;
    }
    // A bright dot with a dark rim reads on skin and on heat maps alike.
    return select(vec4(0.9, 0.02, 0.02, 1.0), vec4(0.05, 0.0, 0.0, 1.0), r2 > 0.5);
}
