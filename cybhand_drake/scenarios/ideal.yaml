# The paper's case as the model sees it: plant = model, true state sensed, torque unlimited.
# Every key at its default; this file exists so that studies and scripts can name it.
{}
