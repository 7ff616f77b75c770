//! Everything about one picture except the face's coefficients: camera, pose, light and colour
//! transform (scalismo-faces' `RenderParameter` without the `momo` part).

use super::camera::Camera;
use super::color_transform::ColorTransform;
use super::pose::Pose;
use super::sh_light::ShLight;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub camera: Camera,
    pub pose: Pose,
    pub light: ShLight,
    pub color_transform: ColorTransform,
}

impl Scene {
    pub fn new(width: u32, height: u32) -> Self {
        Scene {
            camera: Camera::new(width, height),
            pose: Pose::default(),
            light: ShLight::default(),
            color_transform: ColorTransform::default(),
        }
    }
}

/// The f32 view of a scene shared by the shaders and their CPU twins, so both compute from the
/// same rounded numbers. Layout matches `struct View` in `shaders/render_common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct View {
    /// Rotation rows (xyz, 0).
    pub rotation: [[f32; 4]; 3],
    /// Translation (xyz), focal length in pixels.
    pub translation_focal: [f32; 4],
    /// Principal point (px), near, far.
    pub centre_near_far: [f32; 4],
    /// Width, height, triangle count, vertex count.
    pub size: [u32; 4],
    /// Light, premultiplied by the Lambert factors and basis constants: 9 × (rgb, 0).
    pub light: [[f32; 4]; 9],
    /// Colour transform gain (rgb) and contrast.
    pub gain_contrast: [f32; 4],
    /// Colour transform offset (rgb); 1 in w asks the device to keep the rendered colours.
    pub offset: [f32; 4],
    /// Foreground: −3/2·ln(2πσ²) + ln(1 − ρ), 1/(2σ²); occlusion: ln ρ, 1 if ρ > 0 (a face
    /// pixel's term is then max(foreground, background + ln ρ) − background).
    pub likelihood: [f32; 4],
}

impl View {
    pub fn new(
        scene: &Scene,
        triangles: usize,
        vertices: usize,
        pixel: &super::likelihood::PixelModel,
    ) -> Self {
        let r = scene.pose.rotation();
        let rows = [r.row(0), r.row(1), r.row(2)];
        let t = scene.pose.translation;
        let c = scene.camera.centre_px();
        let mut light = [[0f32; 4]; 9];
        let k = super::sh_light::lambert_constants();
        for j in 0..9 {
            for ch in 0..3 {
                light[j][ch] = (scene.light.coefficients[j][ch] * k[j]) as f32;
            }
        }
        let ct = scene.color_transform;
        View {
            rotation: rows.map(|v| [v.x as f32, v.y as f32, v.z as f32, 0.0]),
            translation_focal: [
                t[0] as f32,
                t[1] as f32,
                t[2] as f32,
                scene.camera.focal_px() as f32,
            ],
            centre_near_far: [
                c[0] as f32,
                c[1] as f32,
                scene.camera.near as f32,
                scene.camera.far as f32,
            ],
            size: [
                scene.camera.width,
                scene.camera.height,
                triangles as u32,
                vertices as u32,
            ],
            light,
            gain_contrast: [
                ct.gain[0] as f32,
                ct.gain[1] as f32,
                ct.gain[2] as f32,
                ct.contrast as f32,
            ],
            offset: [
                ct.offset[0] as f32,
                ct.offset[1] as f32,
                ct.offset[2] as f32,
                0.0,
            ],
            likelihood: {
                let rho = pixel.occlusion;
                let on = rho > 0.0;
                [
                    (pixel.foreground_constant() + if on { (1.0 - rho).ln() } else { 0.0 }) as f32,
                    (0.5 / (pixel.sigma * pixel.sigma)) as f32,
                    if on { rho.ln() as f32 } else { 0.0 },
                    if on { 1.0 } else { 0.0 },
                ]
            },
        }
    }

    pub fn width(&self) -> usize {
        self.size[0] as usize
    }

    pub fn height(&self) -> usize {
        self.size[1] as usize
    }
}
