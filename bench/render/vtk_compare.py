#!/usr/bin/env python3
"""vmdsm against VTK on the same volume, camera and image size, in one run (the
renderer-speed targets, as ratios). Run it on a quiet machine; it prints one table and the ratios.

VTK side (pip `vtk` in a scratch venv, never a product dependency; offscreen through EGL/llvmpipe
or whatever the wheel finds):
  * isosurface: vtkFlyingEdges3D at the isovalue, then the first render ("isovalue change to
    image"), then an orbit of --frames frames (azimuth steps), median frame wall time;
  * MIP: vtkFixedPointVolumeRayCastMapper, blend mode maximum intensity, the same orbit.
vmdsm side: bench/render/render_perf_bench on the bricked dataset, variants lambertian (scalar),
packets and mip, one thread (CPU time) and the pool (--threads, wall).

With --dvr LO HI A, direct volume rendering as well (issue 15 item 8): the transfer function is
opacity 0 at value LO rising linearly to A (per voxel) at HI, grayscale colour over [LO, HI],
no shading, sample distance --dvr-step voxels on both sides (VTK: trilinear interpolation,
AutoAdjustSampleDistances off, image sample distance 1, the same background). VTK:
vtkFixedPointVolumeRayCastMapper and vtkSmartVolumeMapper forced to its CPU ray cast; vmdsm: the
dvr (sampled) and dvr/preint variants. Error: every image at the start view against vmdsm's
pre-integrated render at step 0.05 without early termination (RMSE and max over RGB; VTK's
images are 8-bit, which alone gives an RMSE of about 0.001).

    python3 -m venv /work/venv-vtk && /work/venv-vtk/bin/pip install vtk
    /work/venv-vtk/bin/python bench/render/vtk_compare.py \\
        --volume ../shared/datasets/bonsai_ct_uint8/bonsai.nii.gz --dataset data/bonsai.vmdsm \\
        --iso 40 --bench build/release/bench/render_perf_bench [--size 512] [--frames 9]

The camera is the bench's (bench_common.h frameVolume): looking at the centre from direction
(-0.8, 0.55, 0.45), vertical field of view 35°, at the distance where the bounding sphere fits,
+z up. VTK times are wall clock of the calling thread (its renderers use the cores they like);
say so when quoting them.
"""
import argparse
import csv
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time


def vtk_side(args):
    import vtk
    reader = vtk.vtkNIFTIImageReader()
    reader.SetFileName(args.volume)
    reader.Update()
    img = reader.GetOutput()
    dims = img.GetDimensions()
    sp = img.GetSpacing()
    img.SetOrigin(0, 0, 0)
    centre = [0.5 * (dims[a] - 1) * sp[a] for a in range(3)]
    radius = 0.5 * math.sqrt(sum(((dims[a] - 1) * sp[a]) ** 2 for a in range(3)))
    frm = [-0.8, 0.55, 0.45]
    n = math.sqrt(sum(x * x for x in frm))
    dist = radius / math.sin(0.5 * math.radians(35.0))
    eye = [centre[a] + frm[a] / n * dist for a in range(3)]

    def window():
        win = vtk.vtkRenderWindow()
        win.SetOffScreenRendering(1)
        win.SetSize(args.size, args.size)
        ren = vtk.vtkRenderer()
        win.AddRenderer(ren)
        cam = ren.GetActiveCamera()
        cam.SetPosition(*eye)
        cam.SetFocalPoint(*centre)
        cam.SetViewUp(0, 0, 1)
        cam.SetViewAngle(35.0)
        return win, ren, cam

    def orbit(win, ren, cam):
        times = []
        for _ in range(args.frames):
            cam.Azimuth(360.0 / args.frames)
            ren.ResetCameraClippingRange()
            t0 = time.perf_counter()
            win.Render()
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    out = {}
    win, ren, cam = window()
    t0 = time.perf_counter()
    fe = vtk.vtkFlyingEdges3D()
    fe.SetInputData(img)
    fe.SetValue(0, args.iso)
    fe.ComputeNormalsOn()
    fe.Update()
    t1 = time.perf_counter()
    mapper = vtk.vtkPolyDataMapper()
    mapper.SetInputConnection(fe.GetOutputPort())
    mapper.ScalarVisibilityOff()
    actor = vtk.vtkActor()
    actor.SetMapper(mapper)
    ren.AddActor(actor)
    ren.ResetCameraClippingRange()
    win.Render()
    t2 = time.perf_counter()
    out['vtk_flying_edges_s'] = t1 - t0
    out['vtk_iso_change_to_image_s'] = t2 - t0
    out['vtk_triangles'] = fe.GetOutput().GetNumberOfCells()
    out['vtk_iso_orbit_frame_s'] = orbit(win, ren, cam)

    win, ren, cam = window()
    vm = vtk.vtkFixedPointVolumeRayCastMapper()
    vm.SetInputData(img)
    vm.SetBlendModeToMaximumIntensity()
    lo, hi = img.GetScalarRange()
    prop = vtk.vtkVolumeProperty()
    tf = vtk.vtkPiecewiseFunction()
    tf.AddPoint(lo, 1.0)
    tf.AddPoint(hi, 1.0)
    col = vtk.vtkColorTransferFunction()
    col.AddRGBPoint(lo, 0, 0, 0)
    col.AddRGBPoint(hi, 1, 1, 1)
    prop.SetScalarOpacity(tf)
    prop.SetColor(col)
    vol = vtk.vtkVolume()
    vol.SetMapper(vm)
    vol.SetProperty(prop)
    ren.AddVolume(vol)
    ren.ResetCameraClippingRange()
    win.Render()  # first frame: the mapper's set-up
    out['vtk_mip_orbit_frame_s'] = orbit(win, ren, cam)
    if args.dvr:
        out.update(vtk_dvr(args, img, window, orbit))
    return out


BACKGROUND = (0.08, 0.08, 0.1)  # the renderer's default (frame_spec.h)


def vtk_dvr(args, img, window, orbit):
    import vtk
    import numpy as np
    from vtk.util import numpy_support
    lo, hi, a = args.dvr
    out = {}
    mappers = {
        'fixedpoint': vtk.vtkFixedPointVolumeRayCastMapper,
        'smart': vtk.vtkSmartVolumeMapper,
    }
    for name, cls in mappers.items():
        win, ren, cam = window()
        ren.SetBackground(*BACKGROUND)
        vm = cls()
        vm.SetInputData(img)
        vm.SetBlendModeToComposite()
        if name == 'smart':
            vm.SetRequestedRenderModeToRayCast()
            vm.SetInteractiveAdjustSampleDistances(0)
        vm.SetAutoAdjustSampleDistances(0)
        vm.SetSampleDistance(args.dvr_step)
        if name == 'fixedpoint':
            vm.SetImageSampleDistance(1.0)
            vm.SetInteractiveSampleDistance(args.dvr_step)
        prop = vtk.vtkVolumeProperty()
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOff()
        op = vtk.vtkPiecewiseFunction()
        op.AddPoint(lo, 0.0)
        op.AddPoint(hi, a)
        col = vtk.vtkColorTransferFunction()
        col.AddRGBPoint(lo, 0, 0, 0)
        col.AddRGBPoint(hi, 1, 1, 1)
        prop.SetScalarOpacity(op)
        prop.SetScalarOpacityUnitDistance(1.0)
        prop.SetColor(col)
        vol = vtk.vtkVolume()
        vol.SetMapper(vm)
        vol.SetProperty(prop)
        ren.AddVolume(vol)
        ren.ResetCameraClippingRange()
        t0 = time.perf_counter()
        win.Render()  # first frame at the start view: set-up, and the image compared
        out['vtk_dvr_%s_first_frame_s' % name] = time.perf_counter() - t0
        w2i = vtk.vtkWindowToImageFilter()
        w2i.SetInput(win)
        w2i.ReadFrontBufferOff()
        w2i.SetInputBufferTypeToRGB()
        w2i.Update()
        o = w2i.GetOutput()
        arr = numpy_support.vtk_to_numpy(o.GetPointData().GetScalars())
        arr = arr.reshape(args.size, args.size, -1)[::-1, :, :3].astype(np.float64) / 255.0
        out['_vtk_dvr_%s_image' % name] = arr
        out['vtk_dvr_%s_orbit_frame_s' % name] = orbit(win, ren, cam)
    return out


def image_error(a, b):
    import numpy as np
    d = np.abs(a - b)
    return float(np.sqrt(np.mean(d * d))), float(d.max())


def vmdsm_side(args):
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, 'r.csv')
        cmd = [args.bench, '--scene', '%s@%g' % (args.dataset, args.iso), '--only', 'packets',
               '--only', 'mip', '--width', str(args.size), '--height', str(args.size),
               '--repeat', str(args.frames), '--threads', str(args.threads), '--csv', path]
        variants = ['lambertian', 'packets', 'mip']
        if args.dvr:
            cmd += ['--only', 'dvr', '--only', 'dvr/preint', '--dt', str(args.dvr_step),
                    '--dvr-ramp'] + [str(x) for x in args.dvr] + ['--save-images', d]
            variants += ['dvr', 'dvr/preint']
        print('#', ' '.join(cmd), flush=True)
        subprocess.run(cmd, check=True)
        rows = {r['variant']: r for r in csv.DictReader(open(path))}
        out = {}
        for v in variants:
            k = v.replace('/', '_')
            out['vmdsm_%s_cpu_s' % k] = float(rows[v]['cpu_ms']) / 1e3
            out['vmdsm_%s_pool_wall_s' % k] = float(rows[v]['pool_wall_ms']) / 1e3
        if args.dvr:
            import numpy as np
            name = os.path.splitext(os.path.basename(args.dataset))[0]
            for v in ('dvr-reference', 'dvr', 'dvr_preint'):
                raw = np.fromfile(os.path.join(d, '%s-%s.rgbf32' % (name, v)), dtype=np.float32)
                out['_vmdsm_%s_image' % v.replace('-', '_')] = raw.reshape(
                    args.size, args.size, 3).astype(np.float64)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--volume', required=True, help='the original volume (NIfTI) for VTK')
    ap.add_argument('--dataset', required=True, help='the same volume bricked (.vmdsm)')
    ap.add_argument('--iso', type=float, default=40)
    ap.add_argument('--bench', default='build/release/bench/render_perf_bench')
    ap.add_argument('--size', type=int, default=512)
    ap.add_argument('--frames', type=int, default=9)
    ap.add_argument('--threads', type=int, default=2)
    ap.add_argument('--dvr', type=float, nargs=3, metavar=('LO', 'HI', 'A'),
                    help='also DVR: opacity 0 at LO rising to A at HI, grayscale')
    ap.add_argument('--dvr-step', type=float, default=0.5, help='DVR sample distance, voxels')
    args = ap.parse_args()
    r = vtk_side(args)
    r.update(vmdsm_side(args))
    for k, v in r.items():
        if k.startswith('_'):
            continue
        print('%-32s %.4f' % (k, v) if isinstance(v, float) else '%-32s %s' % (k, v))
    rays = args.size * args.size
    best = min(r['vmdsm_lambertian_cpu_s'], r['vmdsm_packets_cpu_s'])
    print('\n# ratios (vmdsm / VTK; targets: iso orbit <= 0.25, iso change <= 0.1, MIP <= 0.5)')
    print('iso orbit frame (1 core CPU)      %.3f' % (best / r['vtk_iso_orbit_frame_s']))
    if args.threads > 0:
        print('iso orbit frame (pool wall)       %.3f' % (r['vmdsm_packets_pool_wall_s'] /
                                                         r['vtk_iso_orbit_frame_s']))
    print('isovalue change to image          %.3f' % (best / r['vtk_iso_change_to_image_s']))
    print('MIP frame (1 core CPU)            %.3f' % (r['vmdsm_mip_cpu_s'] /
                                                     r['vtk_mip_orbit_frame_s']))
    print('vmdsm Mrays/s per core: scalar %.2f, packets %.2f, MIP %.2f' % (
        rays / r['vmdsm_lambertian_cpu_s'] / 1e6, rays / r['vmdsm_packets_cpu_s'] / 1e6,
        rays / r['vmdsm_mip_cpu_s'] / 1e6))
    if args.dvr:
        ref = r['_vmdsm_dvr_reference_image']
        print('\n# DVR at step %g (target: vmdsm <= 0.5x VTK at equal or lower error)' %
              args.dvr_step)
        print('%-22s %10s %10s %9s %9s' % ('renderer', 'frame s', 'vs fixed', 'RMSE', 'max'))
        fixed = r['vtk_dvr_fixedpoint_orbit_frame_s']
        rowsOut = [('vtk fixedpoint (wall)', fixed, r['_vtk_dvr_fixedpoint_image']),
                   ('vtk smart/raycast (wall)', r['vtk_dvr_smart_orbit_frame_s'],
                    r['_vtk_dvr_smart_image']),
                   ('vmdsm dvr (1 core CPU)', r['vmdsm_dvr_cpu_s'], r['_vmdsm_dvr_image']),
                   ('vmdsm preint (1 core)', r['vmdsm_dvr_preint_cpu_s'],
                    r['_vmdsm_dvr_preint_image'])]
        if args.threads > 0:
            rowsOut += [('vmdsm dvr (pool wall)', r['vmdsm_dvr_pool_wall_s'], r['_vmdsm_dvr_image']),
                        ('vmdsm preint (pool)', r['vmdsm_dvr_preint_pool_wall_s'],
                         r['_vmdsm_dvr_preint_image'])]
        for name, t, im in rowsOut:
            rmse, mx = image_error(im, ref)
            print('%-22s %10.4f %10.3f %9.5f %9.4f' % (name, t, t / fixed, rmse, mx))


if __name__ == '__main__':
    sys.exit(main())
