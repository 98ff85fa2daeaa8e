<?xml version="1.0" encoding="UTF-8"?>
<testsuites>
  <testsuite name="lcsim regress" tests="21" failures="0">
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 0"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 1"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 2"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 3"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 4"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 5"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 6"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 7"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 8"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 9"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 10"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 11"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 12"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 13"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 14"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 15"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 16"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 17"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 18"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="seed 19"/>
    <testcase classname="lcsim.regress.cdt-apf-mpc" name="all seeds"/>
  </testsuite>
</testsuites>
