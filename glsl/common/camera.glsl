// The camera, scene-local.
uniform vec3 u_eye_local;       // camera position, scene-local
uniform vec3 u_view_forward;    // unit camera viewing direction
