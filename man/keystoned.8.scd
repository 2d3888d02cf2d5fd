keystoned(8)

# NAME

keystoned - keystone-correction daemon for a pico-projector with a camera

# SYNOPSIS

*keystoned* [*--config* _FILE_] [*--socket* _PATH_] [*--trace* _FILE_]

*keystoned* *--replay* _DIR_ [*--trace* _FILE_] [*--fixed-point*]

*keystoned* *--check-config* _FILE_

*keystoned* *--list-cameras* | *--list-displays*

*keystoned* *--version* | *--help*

# DESCRIPTION

*keystoned* keeps the picture of a pico-projector rectangular and undistorted
on the wall while the projector moves. The camera beside the projector
watches a thin green frame that the projector draws around the content; a
particle filter tracks the plane of the wall in every camera frame, and the
content is pre-warped on the GPU and shown on a DRM/KMS plane.

The daemon runs one event loop (sd-event) for the camera, the display, the
control socket, signals and the systemd watchdog. It is started by
*keystoned.service*, as the system user *keystoned*, with its control socket
*/run/keystoned/control.sock* passed in by *keystoned.socket*. It reports
READY=1 to systemd once the first camera frame is processed.

Its states are *searching* (no green frame found yet), *tracking* (the wall's
plane is known and the pre-warp follows it), *paused* (the last good
correction stays on the projector), *surface* (the stored surface map drives
the output) and *no_camera* (the camera is unplugged or not there yet: the
socket keeps serving, the camera is opened again with back-off, and the
state goes back to searching, or paused, when it returns). *keystonectl*(1) queries and changes
them.

# OPTIONS

*--config* _FILE_
	Run the daemon with this configuration, a TOML file described in
	*keystoned.conf*(5). Default: _/etc/keystoned/keystoned.conf_.

*--socket* _PATH_
	The control socket to listen on when systemd passes none; overrides
	*socket* of the configuration.

*--check-config* _FILE_
	Read and validate a configuration file, print "_FILE_: ok" and exit 0;
	on an error print _FILE_:_LINE_: _KEY_: _reason_ and exit 1.

*--list-cameras*
	List the V4L2 video devices with their names and whether they capture.

*--list-displays*
	List the DRM cards with their connectors, modes, CRTCs and planes, as
	the _[display]_ keys of *keystoned.conf*(5) name them.

*--replay* _DIR_
	Play a recorded or simulated scene directory (calibration.yml,
	scene.yml, frames/000000.png ...) through the pipeline as fast as it
	goes, without a display, and exit 0 after the last frame.

*--trace* _FILE_
	Write one JSON object per processed frame (frame, state, plane,
	H_cam_proj, prewarp, content, ms) to _FILE_; with *--replay* the
	default is standard output.

*--fixed-point*
	With *--replay*: run the particle filter in Q16.16 fixed point, as on
	boards without a fast floating-point unit.

*--version*
	Print the version and exit.

*--help*, *-h*
	Print a summary of the options and exit.

# SIGNALS

*SIGTERM*, *SIGINT*
	Stop cleanly: the control socket is removed and the exit status is 0.

*SIGHUP*
	Reload what can change at run time from the configuration file
	(*systemctl reload keystoned*).

# FILES

_/etc/keystoned/keystoned.conf_
	The configuration, see *keystoned.conf*(5).

_/var/lib/keystoned/_
	The state directory: _calibration.yml_ (the projector-camera pair),
	_state.json_, snapshots and recordings. A corrupt file is renamed
	_\*.corrupt_ and reported by *keystonectl status*.

_/run/keystoned/control.sock_
	The control socket: one JSON object a line each way. Members of the
	group *keystone* may use it.

# EXIT STATUS

0 on a clean stop or a finished replay, 1 on an error (with one line on
standard error saying what failed and why), 2 on a usage error. systemd
restarts the daemon after a failure.

# SEE ALSO

*keystonectl*(1), *keystone-tool*(1), *keystoned.conf*(5),
*systemd.service*(5), */usr/share/doc/keystoned/README.md*
