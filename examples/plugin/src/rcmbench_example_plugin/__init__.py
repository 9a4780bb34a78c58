"""An rcmbench plug-in: a damped-least-squares controller and a 3-DoF feature set."""
