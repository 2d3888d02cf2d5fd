keystoned.conf(5)

# NAME

keystoned.conf - configuration of the keystone-correction daemon

# SYNOPSIS

_/etc/keystoned/keystoned.conf_

# DESCRIPTION

*keystoned*(8) reads a TOML file of the tables below. Every key may be left
out and takes its default. An unknown table or key, a value of the wrong
type or out of range is an error that names the file, the line and the key
(_FILE_:_LINE_: _KEY_: _reason_); *keystoned --check-config* _FILE_ checks a
file without starting the daemon. After an edit, *systemctl reload
keystoned* (SIGHUP) applies what can change at run time.

The packaged file is a conffile: an upgrade keeps your edits.

# [daemon]

*state_directory* = _PATH_
	Where calibration.yml, state.json, snapshots and recordings live.
	Default: systemd's StateDirectory= (_/var/lib/keystoned_).

*socket* = _PATH_
	The control socket when systemd passes none. Default:
	_/run/keystoned/control.sock_.

*control_group* = _NAME_
	The group whose members may use the control socket. Default: *keystone*.

*max_clients* = _N_
	Control connections served at once, 1..1024. Default: 16.

*max_clients_per_uid* = _N_
	At most this many control clients of one user (default 8, 1..1024).

*idle_timeout* = _SECONDS_
	A control client that sends nothing for this long is closed (default
	60, 0 never); subscribers and clients waiting for a reply are exempt.

*worker_queue* = _N_
	Jobs the file worker (snapshots, recordings, state writes, decoding)
	may hold; a request beyond it is answered *busy* (default 16, 1..1024).

*watchdog* = _BOOL_
	Ping the systemd watchdog (WatchdogSec= of the unit). Default: true.

# [camera]

*source* = "v4l2" | "libcamera" | "sim" | "replay"
	Where camera frames come from: a V4L2 device (a USB UVC camera), the
	simulated rig, or a recorded scene directory.

*device* = _PATH_
	The V4L2 device, e.g. _/dev/video0_ (*keystoned --list-cameras*).

*pixel_format* = "auto" | "yuyv" | "mjpeg" | "nv12" | "grey" | "yuv420"
	The V4L2 capture format; *auto* takes what the camera offers.

*replay_dir* = _DIR_
	With *source* = "replay": the scene directory to play.

*width* = _N_, *height* = _N_
	The camera image size, 16..8192.

*frame_rate* = _FPS_
	The camera frame rate, 1..240.

*id* = _ID_
	The libcamera camera to open (as *keystoned --list-cameras* lists it);
	the first one when not set.

*settle_s* = _SECONDS_
	Exposure, gain and white balance settle this long after the camera
	starts, then are locked at the values reached (default 2, 0..60).

*projector_refresh_hz* = _HZ_
	The projector's refresh rate: the exposure is chosen as a whole number
	of its periods, so a DLP colour sequence shows no bands (0: not set).

*controls* = { _NAME_ = _VALUE_, ... }
	V4L2 controls by the names *v4l2-ctl* uses (auto_exposure,
	exposure_time_absolute, gain, white_balance_automatic,
	power_line_frequency, ...), set when the camera is opened.

*calibration* = _FILE_
	The projector-camera calibration (OpenCV FileStorage YAML), relative to
	the state directory. Default: calibration.yml.

# [sim]

The simulated rig, with *source* = "sim".

*scenario* = _NAME_
	The motion of the simulated projector (*keystone-tool sim --list*).
	*card* is the projector-camera calibration session: the rig still
	before a dark wall, a white card of 0.45 x 0.32 m held at 12 poses in
	the projection (for *keystonectl calibrate projector --card 0.45x0.32*,
	with *calibration.settle_frames* = 0). *graycode* is the same with a
	printed checkerboard of 7x5 inner corners of 55 mm held 1.6 s at each
	pose (for *keystonectl calibrate projector --inner 7x5 --square
	0.055*, with *calibration.settle_frames* = 0).

*frames* = _N_
	Frames to play, 0 for the scenario's own length.

*loop* = _BOOL_
	Start the scenario again after its last frame.

*pace* = "realtime" | "lockstep"
	*realtime*: the simulated camera keeps the wall clock, and frames the
	daemon cannot process in time are dropped; *lockstep*: the simulated
	world waits for the daemon, one frame per frame processed.

*noise* = _S_
	Camera noise, grey levels 0..100.

*seed* = _N_
	The random seed (a non-negative integer).

*effects* = "_name[=value],..._"
	The simulator's effects and geometry knobs, as
	*keystone-tool sim --effects* takes them (*keystone-tool sim --help* lists them), e.g.
	"knock_yaw=0.3": the camera turned 0.3 degrees on its mount since
	the board was calibrated (the rig renders with the turned camera; the
	calibration it gives the daemon is the board's).

# [display]

*kind* = "kms" | "headless" | "sim-projector"
	*kms*: the projector on DRM/KMS (atomic mode setting, GBM and EGL);
	*headless*: render offscreen and show nothing; *sim-projector*: the
	simulated rig's projector (needs *source* = "sim").

*renderer* = "auto" | "gl" | "cpu"
	*auto*: GL where it works, else the CPU (OpenCV). *kms* always renders
	with GL.

*card* = _NAME_
	The DRM card, "card1" or "/dev/dri/card1". Default: the first card with
	a connected connector (*keystoned --list-displays*).

*connector* = _NAME_
	E.g. "HDMI-A-1". Default: the first connected one.

*mode* = "_W_x_H_" | "_W_x_H_@_HZ_"
	E.g. "1280x720@60". Default: the connector's preferred mode.

*plane* = "primary" | "overlay"
	The plane the content goes to; it must take XRGB8888 or ARGB8888.

# [content]

*pattern* = _NAME_, *image* = _PATH_, *video* = _PATH_
	What is projected, at most one of them: a test pattern (checkerboard,
	grid, bars, white, black), an image or a video file.

*width* = _N_, *height* = _N_
	The content size, 16..8192; its aspect is kept on the wall.

*green_frame_px* = _N_
	Width of the green frame drawn around the content, 1..200 pixels.

# [tracker]

*filter* = "float" | "fixed"
	The particle filter's arithmetic: floating point, or Q16.16 fixed point
	for boards without a fast FPU.

# [surface]

*mode* = "planar" | "surface"
	Planar: the tracker corrects for a flat wall inside the green frame.
	Surface: the stored surface map drives the output, no green frame, no
	tracker. *keystonectl mode* switches at run time (kept in state.json).
	Default: planar; without a usable map the daemon runs planar.

*map* = _FILE_
	The surface map, relative to the state directory. Default:
	surface_map.yml. A map that does not parse is set aside as
	_FILE_.corrupt._N_.

*inner* = "_COLS_x_ROWS_"
	The inner corners of the board *calibrate surface* projects, 3 to 200
	each way. Default: "16x9".

*max_rms_px* = _PX_
	The worst surface fit accepted, viewer camera pixels RMS at the
	corners. Default: 1.0.

*viewer_distance* = _METRES_
	*calibrate surface --triangulate*: how far from the surface, on its
	axis, the virtual viewer stands that the map is made for (0.3 to 100).
	*keystonectl*'s *--viewer-distance* overrides it. Default: 2.5.

*extend* = true | false
	One projector: let the picture reach beyond the checkerboard's corner
	grid into the projector's margin, by up to one square, where the fit
	is shown to extrapolate there (refitted without the grid's outer ring
	of corners, it finds that ring within 0.5 camera px RMS and 1 px
	worst); otherwise, and with two projectors, the picture keeps inside
	the grid. The reply of *calibrate surface* says how far
	(_extended_px_) or why not (_not_extended_). Default: true.

*projectors* = 1 | 2
	Two projectors seen by one viewer camera, as two outputs of this board:
	*calibrate surface* shows the board on each in turn (the other black),
	fits both together, places the content in one rectangle over the
	union of their coverages and blends the overlap (gamma-correct masks
	the renderer applies). The second projector's map is stored beside
	the first as _FILE_.1._EXT_ (surface_map.1.yml). Surface mode needs
	both maps from one calibration. With *[display]* *kind* = "kms" the
	second output is *second_connector*; otherwise it renders offscreen
	(its image in snapshots as output.1.png). Default: 1.

*second_connector* = _NAME_
	The second projector's DRM connector on the same card ("HDMI-A-2"),
	with *kind* = "kms" and *projectors* = 2 only (and required there).
# [calibration]

The live calibrations (*keystonectl calibrate projector*).

*settle_frames* = _N_
	Camera frames to let pass after the projector changes its pattern
	before a frame is taken as showing it: the camera's pipeline latency
	and exposure, 0 to 30. Default: 2 (the simulated rig needs 0).

*max_error_px* = _PX_
	The worst result stored: the mean back-projection error of the crosses
	(or, with the Gray code, the board corners) held out of the fit,
	projector pixels. Default: 1.0.

# EXAMPLE

```
[camera]
source = "v4l2"
device = "/dev/video0"
width = 640
height = 480

[display]
kind = "kms"
mode = "1280x720@60"
```

# SEE ALSO

*keystoned*(8), *keystonectl*(1)
