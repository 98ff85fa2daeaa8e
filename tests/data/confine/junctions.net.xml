<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-16T04:42:37.771142+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="junctions.nod.xml"/>
        <edge-files value="junctions.edg.xml"/>
    </input>

    <output>
        <output-file value="junctions.net.xml"/>
        <output.street-names value="true"/>
    </output>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="200.00,200.00" convBoundary="0.00,0.00,800.00,400.00" origBoundary="-200.00,-200.00,600.00,200.00" projParameter="!"/>

    <edge id=":c_0" function="internal">
        <lane id=":c_0_0" index="0" speed="6.51" length="9.03" shape="195.20,213.60 194.85,211.15 193.80,209.40 192.05,208.35 189.60,208.00"/>
    </edge>
    <edge id=":c_1" function="internal">
        <lane id=":c_1_0" index="0" speed="13.90" length="27.41" shape="195.20,213.60 195.70,205.83 196.80,198.12 197.90,191.35 198.40,186.40"/>
    </edge>
    <edge id=":c_2" function="internal">
        <lane id=":c_2_0" index="0" speed="9.84" length="6.30" shape="198.40,213.60 199.11,207.34"/>
    </edge>
    <edge id=":c_3" function="internal">
        <lane id=":c_3_0" index="0" speed="3.65" length="1.44" shape="198.40,213.60 199.20,212.40"/>
    </edge>
    <edge id=":c_20" function="internal">
        <lane id=":c_20_0" index="0" speed="9.84" length="15.70" shape="199.11,207.34 199.15,206.95 201.40,202.20 205.15,199.35 210.40,198.40"/>
    </edge>
    <edge id=":c_21" function="internal">
        <lane id=":c_21_0" index="0" speed="3.65" length="3.23" shape="199.20,212.40 200.00,212.00 200.80,212.40 201.60,213.60"/>
    </edge>
    <edge id=":c_4" function="internal">
        <lane id=":c_4_0" index="0" speed="7.33" length="11.73" shape="210.40,204.80 207.95,205.35 206.20,207.00 205.15,209.75 204.80,213.60"/>
    </edge>
    <edge id=":c_5" function="internal">
        <lane id=":c_5_0" index="0" speed="13.90" length="21.01" shape="210.40,204.80 204.41,205.30 200.20,206.40 195.88,207.50 189.60,208.00"/>
        <lane id=":c_5_1" index="1" speed="13.90" length="21.01" shape="210.40,201.60 204.41,202.10 200.20,203.20 195.88,204.30 189.60,204.80"/>
        <lane id=":c_5_2" index="2" speed="13.90" length="21.01" shape="210.40,201.60 189.60,201.60"/>
    </edge>
    <edge id=":c_8" function="internal">
        <lane id=":c_8_0" index="0" speed="9.84" length="5.50" shape="210.40,201.60 205.15,200.65 205.02,200.55"/>
    </edge>
    <edge id=":c_9" function="internal">
        <lane id=":c_9_0" index="0" speed="3.65" length="1.44" shape="210.40,201.60 209.20,200.80"/>
    </edge>
    <edge id=":c_22" function="internal">
        <lane id=":c_22_0" index="0" speed="9.84" length="16.49" shape="205.02,200.55 201.40,197.80 199.15,193.05 198.40,186.40"/>
    </edge>
    <edge id=":c_23" function="internal">
        <lane id=":c_23_0" index="0" speed="3.65" length="3.23" shape="209.20,200.80 208.80,200.00 209.20,199.20 210.40,198.40"/>
    </edge>
    <edge id=":c_10" function="internal">
        <lane id=":c_10_0" index="0" speed="8.00" length="14.19" shape="201.60,186.40 202.15,190.25 203.80,193.00 206.55,194.65 210.40,195.20"/>
    </edge>
    <edge id=":c_11" function="internal">
        <lane id=":c_11_0" index="0" speed="13.90" length="27.30" shape="201.60,186.40 202.10,191.35 203.20,198.12 204.30,205.83 204.80,213.60"/>
        <lane id=":c_11_1" index="1" speed="13.90" length="27.30" shape="201.60,186.40 201.60,213.60"/>
    </edge>
    <edge id=":c_13" function="internal">
        <lane id=":c_13_0" index="0" speed="9.84" length="8.98" shape="201.60,186.40 200.85,193.05 199.87,195.12"/>
    </edge>
    <edge id=":c_14" function="internal">
        <lane id=":c_14_0" index="0" speed="3.65" length="1.44" shape="201.60,186.40 200.80,187.60"/>
    </edge>
    <edge id=":c_24" function="internal">
        <lane id=":c_24_0" index="0" speed="9.84" length="13.01" shape="199.87,195.12 198.60,197.80 194.85,200.65 189.60,201.60"/>
    </edge>
    <edge id=":c_25" function="internal">
        <lane id=":c_25_0" index="0" speed="3.65" length="3.23" shape="200.80,187.60 200.00,188.00 199.20,187.60 198.40,186.40"/>
    </edge>
    <edge id=":c_15" function="internal">
        <lane id=":c_15_0" index="0" speed="7.33" length="11.73" shape="189.60,192.00 193.45,191.65 196.20,190.60 197.85,188.85 198.40,186.40"/>
    </edge>
    <edge id=":c_16" function="internal">
        <lane id=":c_16_0" index="0" speed="13.90" length="21.12" shape="189.60,192.00 195.88,192.50 200.20,193.60 204.41,194.70 210.40,195.20"/>
        <lane id=":c_16_1" index="1" speed="13.90" length="21.12" shape="189.60,195.20 195.88,195.70 200.20,196.80 204.41,197.90 210.40,198.40"/>
    </edge>
    <edge id=":c_18" function="internal">
        <lane id=":c_18_0" index="0" speed="9.84" length="4.01" shape="189.60,198.40 193.55,199.11"/>
    </edge>
    <edge id=":c_19" function="internal">
        <lane id=":c_19_0" index="0" speed="3.65" length="1.44" shape="189.60,198.40 190.80,199.20"/>
    </edge>
    <edge id=":c_26" function="internal">
        <lane id=":c_26_0" index="0" speed="9.84" length="17.98" shape="193.55,199.11 194.85,199.35 198.60,202.20 200.85,206.95 201.60,213.60"/>
    </edge>
    <edge id=":c_27" function="internal">
        <lane id=":c_27_0" index="0" speed="3.65" length="3.23" shape="190.80,199.20 191.20,200.00 190.80,200.80 189.60,201.60"/>
    </edge>
    <edge id=":e_0" function="internal">
        <lane id=":e_0_0" index="0" speed="16.95" length="7.66" shape="430.50,195.20 434.41,201.99"/>
        <lane id=":e_0_1" index="1" speed="16.95" length="7.66" shape="430.50,198.40 433.78,205.13"/>
    </edge>
    <edge id=":e_2" function="internal">
        <lane id=":e_2_0" index="0" speed="3.65" length="4.67" shape="430.50,198.40 431.70,199.20 432.10,200.00 431.70,200.80 430.50,201.60"/>
    </edge>
    <edge id=":n_0" function="internal">
        <lane id=":n_0_0" index="0" speed="3.65" length="4.67" shape="201.60,400.00 200.80,401.20 200.00,401.60 199.20,401.20 198.40,400.00"/>
    </edge>
    <edge id=":r_0" function="internal">
        <lane id=":r_0_0" index="0" allow="passenger bus" speed="3.65" length="1.44" shape="596.94,200.88 595.97,199.82"/>
    </edge>
    <edge id=":r_2" function="internal">
        <lane id=":r_2_0" index="0" allow="passenger bus" speed="3.65" length="3.23" shape="595.97,199.82 595.77,198.94 596.36,198.26 597.71,197.78"/>
    </edge>
    <edge id=":r_1" function="internal">
        <lane id=":r_1_0" index="0" allow="passenger bus" speed="17.63" length="10.06" shape="587.81,197.54 590.73,197.00 592.78,196.85 594.82,197.10 597.71,197.78"/>
    </edge>
    <edge id=":r2_0" function="internal">
        <lane id=":r2_0_0" index="0" allow="passenger bus" speed="3.65" length="4.67" shape="800.39,248.45 801.36,249.51 801.55,250.39 800.97,251.07 799.61,251.55"/>
    </edge>
    <edge id=":s_0" function="internal">
        <lane id=":s_0_0" index="0" speed="3.65" length="4.67" shape="198.40,0.00 199.20,-1.20 200.00,-1.60 200.80,-1.20 201.60,0.00"/>
    </edge>
    <edge id=":w_0" function="internal">
        <lane id=":w_0_0" index="0" speed="3.65" length="4.67" shape="0.00,201.60 -1.20,200.80 -1.60,200.00 -1.20,199.20 0.00,198.40"/>
    </edge>

    <edge id="ce" from="c" to="e" priority="-1">
        <lane id="ce_0" index="0" speed="13.90" length="220.10" shape="210.40,195.20 430.50,195.20"/>
        <lane id="ce_1" index="1" speed="13.90" length="220.10" shape="210.40,198.40 430.50,198.40"/>
    </edge>
    <edge id="cn" from="c" to="n" priority="-1">
        <lane id="cn_0" index="0" speed="13.90" length="186.40" shape="204.80,213.60 204.80,400.00"/>
        <lane id="cn_1" index="1" speed="13.90" length="186.40" shape="201.60,213.60 201.60,400.00"/>
    </edge>
    <edge id="cs" from="c" to="s" priority="-1">
        <lane id="cs_0" index="0" speed="13.90" length="186.40" shape="198.40,186.40 198.40,0.00"/>
    </edge>
    <edge id="cw" from="c" to="w" priority="-1">
        <lane id="cw_0" index="0" speed="13.90" length="189.60" shape="189.60,208.00 0.00,208.00"/>
        <lane id="cw_1" index="1" speed="13.90" length="189.60" shape="189.60,204.80 0.00,204.80"/>
        <lane id="cw_2" index="2" speed="13.90" length="189.60" shape="189.60,201.60 0.00,201.60"/>
    </edge>
    <edge id="ec" from="e" to="c" priority="-1">
        <lane id="ec_0" index="0" speed="13.90" length="220.10" shape="430.50,204.80 210.40,204.80"/>
        <lane id="ec_1" index="1" speed="13.90" length="220.10" shape="430.50,201.60 210.40,201.60"/>
    </edge>
    <edge id="er" from="e" to="r" priority="-1" shape="400.00,200.00 500.00,220.00 600.00,200.00">
        <lane id="er_0" index="0" speed="20.00" length="157.07" shape="434.41,201.99 500.00,215.10 587.81,197.54"/>
        <lane id="er_1" index="1" speed="20.00" length="157.07" shape="433.78,205.13 500.00,218.37 588.43,200.68"/>
    </edge>
    <edge id="nc" from="n" to="c" priority="-1">
        <lane id="nc_0" index="0" speed="13.90" length="186.40" shape="195.20,400.00 195.20,213.60"/>
        <lane id="nc_1" index="1" speed="13.90" length="186.40" shape="198.40,400.00 198.40,213.60"/>
    </edge>
    <edge id="r2r" from="r2" to="r" priority="-1">
        <lane id="r2r_0" index="0" disallow="pedestrian" speed="20.00" length="208.91" shape="799.61,251.55 596.94,200.88"/>
    </edge>
    <edge id="rr2" from="r" to="r2" priority="-1">
        <lane id="rr2_0" index="0" allow="passenger bus" speed="20.00" length="208.91" shape="597.71,197.78 800.39,248.45"/>
    </edge>
    <edge id="sc" from="s" to="c" priority="-1">
        <lane id="sc_0" index="0" speed="13.90" length="186.40" shape="201.60,0.00 201.60,186.40"/>
    </edge>
    <edge id="wc" from="w" to="c" name="Main Street" priority="-1">
        <lane id="wc_0" index="0" speed="13.90" length="189.60" shape="0.00,192.00 189.60,192.00"/>
        <lane id="wc_1" index="1" speed="13.90" length="189.60" shape="0.00,195.20 189.60,195.20"/>
        <lane id="wc_2" index="2" speed="13.90" length="189.60" shape="0.00,198.40 189.60,198.40"/>
    </edge>

    <tlLogic id="c" type="static" programID="0" offset="0">
        <phase duration="33" state="rrrrGGGGggrrrrrGGGgg"/>
        <phase duration="3"  state="rrrryyyyggrrrrryyygg"/>
        <phase duration="6"  state="rrrrrrrrGGrrrrrrrrGG"/>
        <phase duration="3"  state="rrrrrrrryyrrrrrrrryy"/>
        <phase duration="33" state="GGggrrrrrrGGGggrrrrr"/>
        <phase duration="3"  state="yyggrrrrrryyyggrrrrr"/>
        <phase duration="6"  state="rrGGrrrrrrrrrGGrrrrr"/>
        <phase duration="3"  state="rryyrrrrrrrrryyrrrrr"/>
    </tlLogic>

    <junction id="c" type="traffic_light" x="200.00" y="200.00" incLanes="nc_0 nc_1 ec_0 ec_1 sc_0 wc_0 wc_1 wc_2" intLanes=":c_0_0 :c_1_0 :c_20_0 :c_21_0 :c_4_0 :c_5_0 :c_5_1 :c_5_2 :c_22_0 :c_23_0 :c_10_0 :c_11_0 :c_11_1 :c_24_0 :c_25_0 :c_15_0 :c_16_0 :c_16_1 :c_26_0 :c_27_0" shape="193.60,213.60 206.40,213.60 206.51,211.40 206.84,209.60 207.40,208.20 208.18,207.20 209.18,206.60 210.40,206.40 210.40,193.60 208.20,193.40 206.40,192.80 205.00,191.80 204.00,190.40 203.40,188.60 203.20,186.40 196.80,186.40 196.00,188.62 195.00,189.40 193.60,189.96 191.80,190.29 189.60,190.40 189.60,209.60 191.82,210.04 192.60,210.60 193.16,211.38 193.49,212.38">
        <request index="0"  response="00000000000011100000" foes="00000000000011100000" cont="0"/>
        <request index="1"  response="01111000000111100000" foes="01111110000111100000" cont="0"/>
        <request index="2"  response="01110001100111100000" foes="01110001101111100000" cont="1"/>
        <request index="3"  response="01000001100000000000" foes="01000001100000000000" cont="1"/>
        <request index="4"  response="00000000000000000000" foes="00000001100000000000" cont="0"/>
        <request index="5"  response="00000000000000000100" foes="11000011100000000111" cont="0"/>
        <request index="6"  response="00000000000000000100" foes="11000011100000000111" cont="0"/>
        <request index="7"  response="00000010000000000100" foes="11000011100000000111" cont="0"/>
        <request index="8"  response="00111010000000000100" foes="00111111100000000110" cont="1"/>
        <request index="9"  response="00110000000000000100" foes="00110000000000000100" cont="1"/>
        <request index="10" response="00110000000000000000" foes="00110000000000000000" cont="0"/>
        <request index="11" response="01110000000111110000" foes="01110000000111111100" cont="0"/>
        <request index="12" response="01110000000111110000" foes="01110000000111111100" cont="0"/>
        <request index="13" response="01110000000111100010" foes="11110000000111100010" cont="1"/>
        <request index="14" response="00001000000100000010" foes="00001000000100000010" cont="1"/>
        <request index="15" response="00000000000000000000" foes="00000100000100000010" cont="0"/>
        <request index="16" response="00000010000000000000" foes="00000011111100000110" cont="0"/>
        <request index="17" response="00000010000000000100" foes="00000011111100000110" cont="0"/>
        <request index="18" response="00000010000011100100" foes="00000011100011101110" cont="1"/>
        <request index="19" response="00000010000011100000" foes="00000010000011100000" cont="1"/>
    </junction>
    <junction id="e" type="priority" x="400.00" y="200.00" incLanes="ce_0 ce_1" intLanes=":e_0_0 :e_0_1 :e_2_0" shape="433.47,206.69 434.73,200.42 430.50,193.60 430.50,206.40 431.61,206.41 432.00,206.44 432.38,206.49 432.85,206.57">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n" type="priority" x="200.00" y="400.00" incLanes="cn_0 cn_1" intLanes=":n_0_0" shape="200.00,400.00 206.40,400.00 200.00,400.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="r" type="priority" x="600.00" y="200.00" incLanes="r2r_0 er_0 er_1" intLanes=":r_2_0 :r_1_0" shape="596.55,202.44 598.10,196.23 595.89,195.69 594.22,195.36 592.82,195.23 591.41,195.29 589.73,195.54 587.49,195.97 588.75,202.25 591.63,201.75 592.66,201.70 593.70,201.80 594.92,202.04">
        <request index="0" response="10" foes="10" cont="1"/>
        <request index="1" response="00" foes="01" cont="0"/>
    </junction>
    <junction id="r2" type="right_before_left" x="800.00" y="250.00" incLanes="rr2_0" intLanes=":r2_0_0" shape="800.00,250.00 800.78,246.90 800.00,250.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="s" type="priority" x="200.00" y="0.00" incLanes="cs_0" intLanes=":s_0_0" shape="200.00,0.00 196.80,0.00 200.00,0.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="w" type="priority" x="0.00" y="200.00" incLanes="cw_0 cw_1 cw_2" intLanes=":w_0_0" shape="0.00,200.00 0.00,209.60 0.00,200.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>

    <junction id=":c_20_0" type="internal" x="199.11" y="207.34" incLanes=":c_2_0 sc_0" intLanes=":c_5_0 :c_5_1 :c_5_2 :c_8_0 :c_9_0 :c_10_0 :c_11_0 :c_11_1 :c_16_0 :c_16_1 :c_18_0"/>
    <junction id=":c_21_0" type="internal" x="199.20" y="212.40" incLanes=":c_3_0 ec_0 sc_0 wc_2" intLanes=":c_4_0 :c_11_0 :c_11_1 :c_18_0"/>
    <junction id=":c_22_0" type="internal" x="205.02" y="200.55" incLanes=":c_8_0 wc_0 wc_1" intLanes=":c_1_0 :c_2_0 :c_11_0 :c_11_1 :c_13_0 :c_14_0 :c_15_0 :c_16_0 :c_16_1"/>
    <junction id=":c_23_0" type="internal" x="209.20" y="200.80" incLanes=":c_9_0 nc_1 sc_0 wc_0 wc_1" intLanes=":c_2_0 :c_10_0 :c_16_0 :c_16_1"/>
    <junction id=":c_24_0" type="internal" x="199.87" y="195.12" incLanes=":c_13_0 nc_0" intLanes=":c_0_0 :c_1_0 :c_5_0 :c_5_1 :c_5_2 :c_8_0 :c_16_0 :c_16_1 :c_18_0 :c_19_0"/>
    <junction id=":c_25_0" type="internal" x="200.80" y="187.60" incLanes=":c_14_0 ec_1 nc_0 wc_0" intLanes=":c_1_0 :c_8_0 :c_15_0"/>
    <junction id=":c_26_0" type="internal" x="193.55" y="199.11" incLanes=":c_18_0 ec_0 ec_1" intLanes=":c_1_0 :c_2_0 :c_3_0 :c_4_0 :c_5_0 :c_5_1 :c_5_2 :c_11_0 :c_11_1 :c_13_0"/>
    <junction id=":c_27_0" type="internal" x="190.80" y="199.20" incLanes=":c_19_0 ec_0 ec_1 nc_0 sc_0" intLanes=":c_0_0 :c_5_0 :c_5_1 :c_5_2 :c_13_0"/>
    <junction id=":r_2_0" type="internal" x="595.97" y="199.82" incLanes=":r_0_0 er_0" intLanes=":r_1_0"/>

    <connection from="ce" to="er" fromLane="0" toLane="0" via=":e_0_0" dir="s" state="M"/>
    <connection from="ce" to="er" fromLane="1" toLane="1" via=":e_0_1" dir="s" state="M"/>
    <connection from="ce" to="ec" fromLane="1" toLane="1" via=":e_2_0" dir="t" state="M"/>
    <connection from="cn" to="nc" fromLane="1" toLane="1" via=":n_0_0" dir="t" state="M"/>
    <connection from="cs" to="sc" fromLane="0" toLane="0" via=":s_0_0" dir="t" state="M"/>
    <connection from="cw" to="wc" fromLane="2" toLane="2" via=":w_0_0" dir="t" state="M"/>
    <connection from="ec" to="cn" fromLane="0" toLane="0" via=":c_4_0" tl="c" linkIndex="4" dir="r" state="O"/>
    <connection from="ec" to="cw" fromLane="0" toLane="0" via=":c_5_0" tl="c" linkIndex="5" dir="s" state="O"/>
    <connection from="ec" to="cw" fromLane="1" toLane="1" via=":c_5_1" tl="c" linkIndex="6" dir="s" state="O"/>
    <connection from="ec" to="cw" fromLane="1" toLane="2" via=":c_5_2" tl="c" linkIndex="7" dir="s" state="O"/>
    <connection from="ec" to="cs" fromLane="1" toLane="0" via=":c_8_0" tl="c" linkIndex="8" dir="l" state="o"/>
    <connection from="ec" to="ce" fromLane="1" toLane="1" via=":c_9_0" tl="c" linkIndex="9" dir="t" state="o"/>
    <connection from="er" to="rr2" fromLane="0" toLane="0" via=":r_1_0" dir="s" state="M"/>
    <connection from="nc" to="cw" fromLane="0" toLane="0" via=":c_0_0" tl="c" linkIndex="0" dir="r" state="o"/>
    <connection from="nc" to="cs" fromLane="0" toLane="0" via=":c_1_0" tl="c" linkIndex="1" dir="s" state="o"/>
    <connection from="nc" to="ce" fromLane="1" toLane="1" via=":c_2_0" tl="c" linkIndex="2" dir="l" state="o"/>
    <connection from="nc" to="cn" fromLane="1" toLane="1" via=":c_3_0" tl="c" linkIndex="3" dir="t" state="o"/>
    <connection from="r2r" to="rr2" fromLane="0" toLane="0" via=":r_0_0" dir="t" state="m"/>
    <connection from="rr2" to="r2r" fromLane="0" toLane="0" via=":r2_0_0" dir="t" state="M"/>
    <connection from="sc" to="ce" fromLane="0" toLane="0" via=":c_10_0" tl="c" linkIndex="10" dir="r" state="o"/>
    <connection from="sc" to="cn" fromLane="0" toLane="0" via=":c_11_0" tl="c" linkIndex="11" dir="s" state="o"/>
    <connection from="sc" to="cn" fromLane="0" toLane="1" via=":c_11_1" tl="c" linkIndex="12" dir="s" state="o"/>
    <connection from="sc" to="cw" fromLane="0" toLane="2" via=":c_13_0" tl="c" linkIndex="13" dir="l" state="o"/>
    <connection from="sc" to="cs" fromLane="0" toLane="0" via=":c_14_0" tl="c" linkIndex="14" dir="t" state="o"/>
    <connection from="wc" to="cs" fromLane="0" toLane="0" via=":c_15_0" tl="c" linkIndex="15" dir="r" state="O"/>
    <connection from="wc" to="ce" fromLane="0" toLane="0" via=":c_16_0" tl="c" linkIndex="16" dir="s" state="O"/>
    <connection from="wc" to="ce" fromLane="1" toLane="1" via=":c_16_1" tl="c" linkIndex="17" dir="s" state="O"/>
    <connection from="wc" to="cn" fromLane="2" toLane="1" via=":c_18_0" tl="c" linkIndex="18" dir="l" state="o"/>
    <connection from="wc" to="cw" fromLane="2" toLane="2" via=":c_19_0" tl="c" linkIndex="19" dir="t" state="o"/>

    <connection from=":c_0" to="cw" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":c_1" to="cs" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":c_2" to="ce" fromLane="0" toLane="1" via=":c_20_0" dir="l" state="m"/>
    <connection from=":c_20" to="ce" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":c_3" to="cn" fromLane="0" toLane="1" via=":c_21_0" dir="t" state="m"/>
    <connection from=":c_21" to="cn" fromLane="0" toLane="1" dir="t" state="M"/>
    <connection from=":c_4" to="cn" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":c_5" to="cw" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":c_5" to="cw" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":c_5" to="cw" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":c_8" to="cs" fromLane="0" toLane="0" via=":c_22_0" dir="l" state="m"/>
    <connection from=":c_22" to="cs" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":c_9" to="ce" fromLane="0" toLane="1" via=":c_23_0" dir="t" state="m"/>
    <connection from=":c_23" to="ce" fromLane="0" toLane="1" dir="t" state="M"/>
    <connection from=":c_10" to="ce" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":c_11" to="cn" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":c_11" to="cn" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":c_13" to="cw" fromLane="0" toLane="2" via=":c_24_0" dir="l" state="m"/>
    <connection from=":c_24" to="cw" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":c_14" to="cs" fromLane="0" toLane="0" via=":c_25_0" dir="t" state="m"/>
    <connection from=":c_25" to="cs" fromLane="0" toLane="0" dir="t" state="M"/>
    <connection from=":c_15" to="cs" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":c_16" to="ce" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":c_16" to="ce" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":c_18" to="cn" fromLane="0" toLane="1" via=":c_26_0" dir="l" state="m"/>
    <connection from=":c_26" to="cn" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":c_19" to="cw" fromLane="0" toLane="2" via=":c_27_0" dir="t" state="m"/>
    <connection from=":c_27" to="cw" fromLane="0" toLane="2" dir="t" state="M"/>
    <connection from=":e_0" to="er" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":e_0" to="er" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":e_2" to="ec" fromLane="0" toLane="1" dir="t" state="M"/>
    <connection from=":n_0" to="nc" fromLane="0" toLane="1" dir="t" state="M"/>
    <connection from=":r_0" to="rr2" fromLane="0" toLane="0" via=":r_2_0" dir="t" state="m"/>
    <connection from=":r_2" to="rr2" fromLane="0" toLane="0" dir="t" state="M"/>
    <connection from=":r_1" to="rr2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":r2_0" to="r2r" fromLane="0" toLane="0" dir="t" state="M"/>
    <connection from=":s_0" to="sc" fromLane="0" toLane="0" dir="t" state="M"/>
    <connection from=":w_0" to="wc" fromLane="0" toLane="2" dir="t" state="M"/>

</net>
