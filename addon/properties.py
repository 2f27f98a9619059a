"""Render settings (scene.vxpg) and per-view-layer pass toggles (view_layer.vxpg)."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty


def _update_passes(self: "VXPGViewLayerSettings", context: bpy.types.Context) -> None:
    for vl in context.scene.view_layers:
        vl.update_render_passes()


class VXPGRenderSettings(bpy.types.PropertyGroup):
    samples: IntProperty(name="Samples", description="Samples per pixel to render", default=64, min=1, max=1 << 24)
    time_limit: FloatProperty(name="Time Limit", description="Stop after this many seconds (0 = no limit)",
                              default=0.0, min=0.0, subtype='TIME_ABSOLUTE', unit='TIME_ABSOLUTE')
    seed: IntProperty(name="Seed", description="Seed of the random number streams", default=0, min=0)
    sampling_pattern: EnumProperty(name="Pattern", default='SOBOL_BURLEY', items=[
        ('SOBOL_BURLEY', "Sobol-Burley", "Owen-scrambled Sobol' points, stratified over each pixel's samples (as "
         "Cycles): less noise per sample"),
        ('RANDOM', "Random", "Independent random numbers (for comparisons)")],
        description="Random number pattern of the path samples")
    use_light_tree: BoolProperty(name="Light Tree", default=True,
                                 description="Pick the light for each shadow ray by its power, distance and "
                                 "orientation from the shading point (as Cycles): much less noise with many lights "
                                 "or emissive meshes. Off: by power alone")
    use_adaptive_sampling: BoolProperty(name="Noise Threshold", default=False,
                                        description="Adaptive sampling (as Cycles): stop sampling pixels once "
                                        "their estimated noise is below the threshold; the Sample Count pass "
                                        "shows how many each pixel received")
    adaptive_threshold: FloatProperty(name="Noise Threshold", default=0.01, min=0.0, max=1.0, precision=4,
                                      description="Noise level at which a pixel stops receiving samples "
                                      "(Cycles' scale; typical values 0.1 to 0.001). 0: sample every pixel")
    adaptive_min_samples: IntProperty(name="Min Samples", default=0, min=0, max=4096,
                                      description="Samples every pixel gets before its noise is judged "
                                      "(0 = automatic from the threshold: 64 at 0.01, as Cycles)")
    use_animated_seed: BoolProperty(name="Animated Seed", description="Add the frame number to the seed",
                                    default=False)
    max_bounces: IntProperty(name="Total", description="Maximum number of bounces", default=12, min=0, max=1024)
    diffuse_bounces: IntProperty(name="Diffuse", description="Maximum number of diffuse bounces", default=4,
                                 min=0, max=1024)
    glossy_bounces: IntProperty(name="Glossy", description="Maximum number of glossy bounces", default=4,
                                min=0, max=1024)
    transmission_bounces: IntProperty(name="Transmission", description="Maximum number of transmission bounces",
                                      default=12, min=0, max=1024)
    russian_roulette: EnumProperty(name="Russian Roulette", default='CYCLES', items=[
        ('CYCLES', "Cycles", "Survive with probability sqrt(max throughput), as Cycles"),
        ('THROUGHPUT', "Throughput", "Survive with probability max throughput (at most 0.95), as Mitsuba 3")],
        description="How paths are ended early at random, without bias, where they carry little light")
    russian_roulette_depth: IntProperty(name="Roulette From", default=2, min=0, max=1024,
                                        description="First bounce at which Russian roulette may end a path")
    filter_type: EnumProperty(name="Filter Type", description="Pixel filter", default='BLACKMAN_HARRIS',
                              items=[('BOX', "Box", "Box filter"),
                                     ('BLACKMAN_HARRIS', "Blackman-Harris", "Blackman-Harris filter")])
    filter_width: FloatProperty(name="Width", description="Pixel filter width", default=1.5, min=0.01, max=10.0,
                                subtype='PIXEL')
    # Denoising (Open Image Denoise) and adaptive sampling, named as Cycles'
    use_denoising: BoolProperty(name="Denoise", default=False, description="Denoise the final render with "
                                "Open Image Denoise (the raw image is kept as the Noisy Image pass). Off by "
                                "default so that renders stay unbiased and comparable")
    use_viewport_denoising: BoolProperty(name="Viewport Denoise", default=False,
                                         description="Denoise the viewport image (on a background thread)")
    denoising_input_passes: EnumProperty(name="Passes", default='RGB_ALBEDO_NORMAL', items=[
        ('RGB', "None", "Denoise the colour alone"),
        ('RGB_ALBEDO', "Albedo", "Use the albedo pass to keep texture detail"),
        ('RGB_ALBEDO_NORMAL', "Albedo and Normal", "Use albedo and normal passes to keep texture and "
         "geometric detail")], description="Passes used by the denoiser besides the noisy image")
    denoising_prefilter: EnumProperty(name="Prefilter", default='ACCURATE', items=[
        ('NONE', "None", "No prefiltering: for noise-free albedo and normal passes"),
        ('FAST', "Fast", "Denoise colour and guiding passes together"),
        ('ACCURATE', "Accurate", "Denoise the guiding passes first (keeps the most detail)")],
        description="How the albedo and normal passes are cleaned before denoising")
    denoising_quality: EnumProperty(name="Quality", default='HIGH', items=[
        ('HIGH', "High", "Best quality"), ('BALANCED', "Balanced", "Faster, a little less detail"),
        ('FAST', "Fast", "Fastest (interactive use)")], description="Denoiser quality and speed")
    viewport_denoising_start_sample: IntProperty(name="Start Sample", default=1, min=0, max=1 << 24,
                                                 description="Denoise the viewport image from this sample on")
    threads: IntProperty(name="Threads", description="Render threads (0 = all cores)", default=0, min=0, max=1024)
    # Voxel Path Guiding (Lu et al. 2024)
    use_guiding: BoolProperty(name="Path Guiding", description="Voxel Path Guiding: learn from earlier samples "
                              "where light comes from and aim later paths there. With Adaptive (the default) "
                              "it is kept only where it is measured to pay for its extra work in this frame",
                              default=True)
    guiding_adaptive: BoolProperty(name="Adaptive", description="After a few guided passes, render alternate "
                                   "passes with and without guiding, compare their noise per unit of work for this "
                                   "frame and keep the better one for the remaining samples (guiding costs more per "
                                   "sample and pays only where light arrives indirectly through small openings). "
                                   "Off: guide every pass", default=True)
    guiding_estimator: EnumProperty(name="Estimator", default='PATH', items=[
        ('PATH', "Whole Path", "Continue the path at every diffuse or glossy vertex from a mix of BSDF sampling and "
         "voxels learned per scene region from earlier samples' outgoing light"),
        ('PAPER', "Paper", "The paper's estimator: one extra guided sample for the first bounce's reflected direct "
         "light, combined with the BSDF sample by MIS")])
    guiding_learn_bsdf_fraction: BoolProperty(name="Learn BSDF Fraction", description="Whole Path: learn per "
                                              "scene region how often to continue by BSDF sampling instead of the "
                                              "guide (the guide switches itself off where it does not pay)",
                                              default=True)
    guiding_bsdf_fraction: FloatProperty(name="BSDF Fraction", description="Whole Path: probability of continuing "
                                         "by BSDF sampling where the guide could be used (with Learn BSDF "
                                         "Fraction: the starting value)", default=0.5, min=0.05, max=1.0,
                                         subtype='FACTOR')
    guiding_primary_tables: EnumProperty(name="Primary Tables", default='REGION', items=[
        ('REGION', "Region", "Guide the primary vertex like every other one, from its region's table"),
        ('SUPERPIXEL', "Superpixel", "Guide the primary vertex from the paper's visibility-aware superpixel tables "
         "(learned from the direct light at the first bounce): measured to help at one or two bounces, to cost "
         "more than it saves at eight")])
    guiding_region_size: IntProperty(name="Region Size", description="Whole Path: side of a learning region in "
                                     "voxels (smaller regions learn finer but need more samples)", default=4,
                                     min=1, max=32)
    guiding_resolution: IntProperty(name="Voxel Resolution", description="Guiding voxels per axis", default=64,
                                    min=32, max=256)
    guiding_fit_to_primary: BoolProperty(name="Fit to Camera Hits", description="Fit the voxel grid to the "
                                         "surfaces the camera sees (plus a margin) instead of the whole scene; "
                                         "useful with huge ground planes", default=False)
    guiding_superpixel_size: IntProperty(name="Superpixel Size", description="Superpixel tile size in pixels",
                                         default=32, min=4, max=256, subtype='PIXEL')
    guiding_supervoxels: IntProperty(name="Supervoxels", description="Number of supervoxel clusters", default=32,
                                     min=1, max=256)
    guiding_fuzzy: BoolProperty(name="Fuzzy Superpixels", description="Choose among the 4 nearest superpixels "
                                "(removes superpixel-boundary artefacts)", default=True)
    guiding_mode: EnumProperty(name="Mode", default='PROGRESSIVE', items=[
        ('PROGRESSIVE', "Progressive", "Learn from earlier sample passes' own first-bounce samples (no extra rays)"),
        ('REFERENCE', "Reference", "A separate injection sample and a full rebuild every pass, like the paper")])
    guiding_second_bounce: BoolProperty(name="Second Bounce", description="Also guide the second bounce with the "
                                        "global voxel distribution", default=False)
    guiding_mis: EnumProperty(name="MIS Heuristic", default='POWER', items=[
        ('POWER', "Power", "Power heuristic (beta = 2)"), ('BALANCE', "Balance", "Balance heuristic")])
    guiding_global_only: BoolProperty(name="Global Voxels Only", description="Ablation: ignore superpixels and "
                                      "supervoxels, sample voxels by importance only", default=False)
    # Viewport (Rendered shading)
    viewport_samples: IntProperty(name="Viewport Samples", description="Samples per pixel in the viewport "
                                  "(0 = keep refining until the view changes)", default=1024, min=0, max=1 << 24)
    viewport_pixel_size: EnumProperty(name="Navigation Pixel Size", default='4', description="Render the first "
                                      "sample after every change at this pixel size, so navigating and editing "
                                      "stay responsive; full resolution follows at once",
                                      items=[('1', "1x", "No reduced-resolution preview"), ('2', "2x", ""),
                                             ('4', "4x", ""), ('8', "8x", "")])
    viewport_pause: BoolProperty(name="Pause", description="Pause viewport rendering", default=False)
    max_film_memory: FloatProperty(name="Max Film Memory", description="Refuse renders whose film, guide, "
                                   "textures and BVHs would need more than this many GiB (estimated before "
                                   "allocating them)", default=16.0, min=0.1)
    max_texture_memory: FloatProperty(name="Max Texture Memory", default=0.0, min=0.0,
                                      description="Images whose texels would take the scene's textures past "
                                      "this many GiB render magenta with a warning, as do images over 65536 "
                                      "pixels a side (0 = half of the memory Blender may still take)")


class VXPGViewLayerSettings(bpy.types.PropertyGroup):
    use_pass_denoising_data: BoolProperty(name="Denoising Data", default=True, update=_update_passes,
                                          description="Denoising Albedo and Denoising Normal passes")
    use_pass_guiding_debug: BoolProperty(name="Guiding Debug", default=False, update=_update_passes,
                                         description="Superpixel, supervoxel, voxel importance, guide pdf and "
                                         "guided acceptance passes")
    use_pass_sample_count: BoolProperty(name="Sample Count", default=False, update=_update_passes,
                                        description="Per-pixel number of samples")


_classes = (VXPGRenderSettings, VXPGViewLayerSettings)


def register() -> None:
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.Scene.vxpg = PointerProperty(type=VXPGRenderSettings)
    bpy.types.ViewLayer.vxpg = PointerProperty(type=VXPGViewLayerSettings)


def unregister() -> None:
    del bpy.types.ViewLayer.vxpg
    del bpy.types.Scene.vxpg
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
